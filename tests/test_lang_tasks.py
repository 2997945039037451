"""The shipped task files: all valid, and the task-language examples run successfully on the plant."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import TASKS, run_cli

LANG_TASKS = ["lift_cups_and_wipe", "wipe_between_cups", "pick_cup_guarded", "pick_cup_twice", "checklist"]


def test_bt_validate_every_task_file():
    files = sorted(str(p.relative_to(TASKS.parent)) for p in TASKS.glob("*.yaml"))
    assert len(files) >= 6
    r = run_cli("validate", *files)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("ok: ") == len(files)
    r = run_cli("validate", "tasks/lib/pick_place.yaml")
    assert r.returncode == 0 and "library: subtrees pick(" in r.stdout


def test_lift_cups_and_wipe_in_the_plant(tmp_path):
    """An include, a parameterised subtree used twice, a plugin skill and a NOT_HELD fallback."""
    spec = bt_manip.load_task(TASKS / "lift_cups_and_wipe.yaml")
    assert spec.plugins and len(spec.files) == 2
    uses = [n for n in spec.tree.walk() if n.kind == "subtree" and n.subtree == "pick"]
    assert [u.args["object"] for u in uses] == ["cup_a", "cup_b"]
    out = tmp_path / "r.json"
    r = run_cli("run", "tasks/lift_cups_and_wipe.yaml", "--seed", "2", "--no-log", "--report", str(out))
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    rep = json.loads(out.read_text())
    a, b = rep["objects"]["cup_a"], rep["objects"]["cup_b"]
    # cup_b is held up 15 cm; cup_a is back where it stood, upright on the table
    assert 0.13 < b["position_m"][2] - b["initial_position_m"][2] < 0.17
    assert abs(a["position_m"][2] - a["initial_position_m"][2]) < 0.003
    assert np.hypot(a["position_m"][0] - 0.50, a["position_m"][1] - 0.22) < 0.01
    assert [c["ok"] for c in rep["criteria"]] == [True, True]
    # the fallback reacted to NOT_HELD (nothing held yet) by picking; nothing else failed
    assert [(f["node"], f["reason"]) for f in rep["failures"]] == [
        ("tree.sequence[3].selector.children[0].object_in_gripper", "NOT_HELD")]
    assert "[OK ]     wipe  | wiped 0.024 m^2 [4/4 strokes, 0.80 m swept at 0.030 m]" in r.stdout
    assert rep["safety"]["estop"] is False and rep["safety"]["peak_force_n"] < 40


@pytest.mark.parametrize("name", [t for t in LANG_TASKS if t != "lift_cups_and_wipe"])
def test_example_tasks_succeed(name):
    r = run_task(bt_manip.load_task(TASKS / f"{name}.yaml"), seed=1)
    assert r["exit_code"] == 0, r["failure"]
    assert all(c["ok"] for c in r["criteria"])
