"""The worked plugins of docs/plugins.md on the real plant: read_arm (a leaf reading the arm's
state), shake (a motion relative to the hand, with a speed it cannot reach said in the feedback),
tap (a motion that touches an object: contact_targets)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import py_trees
import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import SIM

PLUGINS = Path(__file__).resolve().parent.parent / "plugins"

PICK = """\
- detect_object: {target: cup, output: "{cup}"}
- plan_grasp:    {object: "{cup}", output: "{grasps}"}
- approach:      {grasp: "{grasps}", chosen: "{grasp}"}
- close_gripper: {max_force_n: 20}
- lift:          {height_m: 0.10}
"""


def _task(tmp_path, plugins: list[str], body: str, success: str = ""):
    p = tmp_path / "t.yaml"
    listed = ", ".join(str(PLUGINS / f) for f in plugins)
    p.write_text(f"task: t\nscene: {SIM / 'table_cup.yaml'}\nplugins: [{listed}]\ntree:\n  sequence:\n"
                 + textwrap.indent(body, "    ") + success)
    return bt_manip.load_task(p)


class _Board:
    """The blackboard and the true cup pose at the end of the run (for the assertions only)."""

    def on_start(self, run):
        pass

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        ns = run.tree.bt_run.namespace
        self.get = lambda k: py_trees.blackboard.Blackboard.get(f"{ns}/{k}")
        self.cup = run.plant.true_pose("cup")
        self.tcp = run.plant.arm.tcp_pose()


def test_read_arm_writes_the_tcp_pose_and_what_is_held(tmp_path):
    spec = _task(tmp_path, ["read_arm.py"], PICK + '- read_arm: {output: "{arm}", grasp: "{grasp}", require_held: true}\n')
    obs = _Board()
    r = run_task(spec, seed=1, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    arm = obs.get("arm")
    assert arm["held"] == "cup"
    assert np.linalg.norm(np.array(arm["tcp_m"]) - obs.tcp[0]) < 0.002
    assert arm["gripper_width_m"] == pytest.approx(0.07, abs=0.003)  # the 70 mm cup
    # the held object's bottom, from the grasp: where the cup's bottom really is (5 cm below its centre)
    bottom_true = np.array(obs.cup[0]) - [0, 0, 0.05]
    assert np.linalg.norm(np.array(arm["object_bottom_m"]) - bottom_true) < 0.005
    r = run_task(_task(tmp_path, ["read_arm.py"], '- read_arm: {output: "{arm}", require_held: true}\n'))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NOT_HELD"
    assert r["failure"]["message"].startswith("nothing between the fingers [opening ")


def test_shake_moves_relative_to_the_hand_and_says_when_it_is_slower(tmp_path):
    spec = _task(tmp_path, ["shake.py"], PICK + '- shake: {grasp: "{grasp}", axis: y, amplitude_m: 0.05, cycles: 2, speed_mps: 0.3}\n',
                 "success:\n  - object_lifted: {object: cup, min_height_m: 0.08}\n")
    r = run_task(spec, seed=1)
    assert r["exit_code"] == 0, r.get("failure")
    fb = _feedback(r["final_tree"], "shake")
    assert fb.startswith("shook cup [4 strokes of 0.100 m along y]"), fb
    # the first 0.05 m stroke at 0.5 m/s^2 cannot reach 0.3 m/s: said, with the speed it peaks at
    assert "(stroke + 1/2 asked 0.30 m/s over 0.050 m: at 0.5 m/s^2 it peaks at 0.16 m/s)" in fb


def test_shake_refuses_an_empty_hand(tmp_path):
    spec = _task(tmp_path, ["shake.py"], PICK + "- open_gripper\n" + '- shake: {grasp: "{grasp}"}\n')
    r = run_task(spec, seed=1)
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NOT_HELD"


def test_tap_touches_the_cup_because_it_names_it_as_a_contact_target(tmp_path):
    spec = _task(tmp_path, ["tap.py"], '- detect_object: {target: cup, output: "{cup}"}\n- tap: {object: "{cup}"}\n')
    obs = _Board()
    r = run_task(spec, seed=0, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    fb = _feedback(r["final_tree"], "tap")
    z = float(fb.split(" at z ")[1].split(" m")[0])
    assert z == pytest.approx(0.625 + 0.10, abs=0.006)  # the fingertips felt the cup's top
    start = np.array(r["objects"]["cup"]["initial_position_m"])
    assert np.linalg.norm(np.array(obs.cup[0]) - start) < 0.003  # not knocked over or pushed
    assert r["safety"]["peak_force_n"] < 15 and not r["safety"]["estop"]


def test_tap_without_contact_targets_is_an_emergency_stop(tmp_path):
    blind = tmp_path / "tap_blind.py"
    blind.write_text(textwrap.dedent(f"""\
        import importlib.util
        import sys
        _s = importlib.util.spec_from_file_location("tap_example", {str(PLUGINS / 'tap.py')!r})
        tap = importlib.util.module_from_spec(_s)
        sys.modules["tap_example"] = tap  # pydantic resolves the annotations through the module
        _s.loader.exec_module(tap)

        class TapBlind(tap.Tap):
            def contact_targets(self):
                return set()  # touches nothing on purpose, as far as the safety monitor knows

        def register(registry):
            registry.register("tap_blind", tap.TapSpec, TapBlind, motion=True)
        """))
    p = tmp_path / "t.yaml"
    p.write_text(f"task: t\nscene: {SIM / 'table_cup.yaml'}\nplugins: [tap_blind.py]\ntree:\n  sequence:\n"
                 '    - detect_object: {target: cup, output: "{cup}"}\n    - tap_blind: {object: "{cup}"}\n')
    r = run_task(bt_manip.load_task(p), seed=0)
    assert r["exit_code"] == 3
    ev = r["safety"]["events"][0]
    assert ev["cause"] == "collision" and "cup" in ev["detail"] and "finger" in ev["detail"]


def _feedback(lines: list[str], kind: str) -> str:
    """The feedback of the first node of ``kind`` in a report's final tree (one line per node)."""
    for line in lines:
        head, _, fb = line.partition("  | ")
        if head.split("]", 1)[1].strip().split(" ")[0] == kind:
            return fb
    return ""
