"""The walking skeleton on the real plant: pick_cup lifts a real cup on several seeds."""

from __future__ import annotations

import json

import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import TASKS, run_cli


@pytest.fixture(scope="module")
def pick_cup():
    return bt_manip.load_task(TASKS / "pick_cup.yaml")


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_pick_cup_lifts_the_cup(pick_cup, seed):
    r = run_task(pick_cup, seed=seed)
    assert r["exit_code"] == 0, r["failure"]
    cup = r["objects"]["cup"]
    rise = cup["position_m"][2] - cup["initial_position_m"][2]
    assert 0.13 <= rise <= 0.17  # lifted 0.15 m, held in the fingers
    # The cup stayed where it was grasped (no teleporting, no dragging across the table).
    dx = cup["position_m"][0] - cup["initial_position_m"][0]
    dy = cup["position_m"][1] - cup["initial_position_m"][1]
    assert (dx * dx + dy * dy) ** 0.5 < 0.01
    assert r["criteria"][0]["ok"] and r["criteria"][0]["value"]["held"]
    assert r["safety"]["peak_force_n"] < 40


def test_same_seed_same_result(pick_cup):
    a, b = run_task(pick_cup, seed=7), run_task(pick_cup, seed=7)
    assert a["objects"] == b["objects"]
    assert a["ticks"] == b["ticks"]


def test_seeds_move_the_cup(pick_cup):
    starts = {tuple(run_task(pick_cup, seed=s)["objects"]["cup"]["initial_position_m"]) for s in (0, 1)}
    assert len(starts) == 2


def test_close_on_nothing_is_no_contact(write_task):
    p = write_task("""\
        task: grab_air
        scene: {SIM}/table_cup.yaml
        tree:
          close_gripper: {max_force_n: 10}
        """)
    r = run_task(bt_manip.load_task(p))
    assert r["exit_code"] == 1
    assert r["failure"]["reason"] == "NO_CONTACT"
    assert r["failure"]["node"] == "tree.close_gripper"


def test_cli_run_writes_report(tmp_path):
    out = tmp_path / "r.json"
    rrd = tmp_path / "run.rrd"
    r = run_cli("run", "tasks/pick_cup.yaml", "--seed", "3", "--report", str(out), "--rerun", str(rrd))
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads(out.read_text())
    assert rep["success"] is True and rep["seed"] == 3 and rep["exit_code"] == 0
    assert rep["objects"]["cup"]["position_m"][2] > rep["objects"]["cup"]["initial_position_m"][2] + 0.1
    assert rep["log"] == str(rrd) and rrd.stat().st_size > 0
    assert "[OK ]   Safety[lift] (safety)" in r.stdout
    assert "SUCCESS: pick_cup seed 3" in r.stdout
