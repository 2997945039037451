"""push on the real plant: the object moves the distance asked, contact with it only, and the
refusals (an object too tall to push, the hand's way through another object)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import SIM


def _load(tmp_path, text: str):
    p = tmp_path / "t.yaml"
    p.write_text(textwrap.dedent(text).replace("{SIM}", str(SIM)))
    return bt_manip.load_task(p)


class _Final:
    def on_start(self, run):
        pass

    def on_tick(self, run):
        if getattr(run.plant.safety, "grasp_targets", None):
            self.targets = {run.plant.body_name(b) for b in run.plant.safety.grasp_targets}

    def on_end(self, run, report):
        self.poses = {n: run.plant.true_pose(n) for n in run.plant.objects}


@pytest.mark.parametrize("seed, direction", [(0, [-1, 0]), (1, [0, 1])])
def test_push_moves_the_box_the_distance_asked(tmp_path, seed, direction):
    spec = _load(tmp_path, f"""\
        task: t
        scene: {{SIM}}/table_boxes.yaml
        tree:
          sequence:
            - detect_object: {{target: base, output: "{{b}}"}}
            - push: {{object: "{{b}}", direction: {direction}, distance_m: 0.06}}
        """)
    obs = _Final()
    r = run_task(spec, seed=seed, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    start = np.array(r["objects"]["base"]["initial_position_m"])
    end = np.array(obs.poses["base"][0])
    moved = end[:2] - start[:2]
    d = np.array(direction, dtype=float)
    assert moved @ d == pytest.approx(0.06, abs=0.01)  # along the push, within 1 cm
    assert abs(moved @ np.array([-d[1], d[0]])) < 0.015  # little sideways
    assert end[2] == pytest.approx(start[2], abs=0.002)  # still flat on the table
    assert obs.targets == {"base"}  # the only object the motion may touch
    assert not r["safety"]["estop"] and r["safety"]["peak_force_n"] < 20


def test_push_along_the_long_side_follows_the_box(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_boxes.yaml
        tree:
          sequence:
            - detect_object: {target: base, output: "{b}"}
            - push: {object: "{b}", direction: [0, 1], frame: long_side, distance_m: 0.04}
        """)
    obs = _Final()
    r = run_task(spec, seed=2, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    from bt_manip.plant.geometry import quat_to_matrix

    start = np.array(r["objects"]["base"]["initial_position_m"])
    moved = np.array(obs.poses["base"][0])[:2] - start[:2]
    long_axis = quat_to_matrix(obs.poses["base"][1])[:2, 0]  # the scene's x: the 0.14 m side
    assert abs(moved @ long_axis) < 0.01  # across the long side, not along it
    assert np.linalg.norm(moved) == pytest.approx(0.04, abs=0.01)


def test_push_refuses_an_object_too_tall_for_the_palm(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          sequence:
            - detect_object: {target: cup, output: "{c}"}
            - push: {object: "{c}", direction: [0, 1], height_m: 0.02}
        """)
    r = run_task(spec)
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NO_ROOM"
    assert r["failure"]["message"].startswith("cup is too tall to push with the fingertips: height_m 0.020 m "
                                              "would put the palm against its side")
    assert np.allclose(r["objects"]["cup"]["position_m"], r["objects"]["cup"]["initial_position_m"], atol=1e-3)


def test_push_refuses_a_way_through_another_object(tmp_path):
    # table_boxes seed 0: pushing the middle box 25 cm toward +y runs the hand into the top box.
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_boxes.yaml
        tree:
          sequence:
            - detect_object: {target: middle, output: "{m}"}
            - push: {object: "{m}", direction: [0, 1], distance_m: 0.25}
        """)
    r = run_task(spec, seed=0)
    assert r["exit_code"] == 1, r.get("failure")
    assert r["failure"]["reason"] == "NO_ROOM"
    assert "the hand would pass through top at" in r["failure"]["message"]
