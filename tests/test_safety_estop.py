"""Collision detection and the emergency stop: latched, the arm holds, every running motion fails
with ESTOP, exit code 3, the event in the report; reset only by the operator, once the cause is gone."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.log.trace import read_trace
from bt_manip.runner import run_task

from .conftest import ROOT, SIM, TASKS, run_cli
from .safety_helpers import PICK, StepProbe, indent

PLUGIN = ROOT / "tests" / "safety_plugin.py"


def test_obstacle_collision_estop_from_the_command_line(tmp_path):
    report_path, trace_path = tmp_path / "r.json", tmp_path / "t.jsonl"
    r = run_cli("run", "tasks/pick_cup.yaml", "--scene", "sim/table_cup_obstacle.yaml", "--no-log",
                "--report", str(report_path), "--trace", str(trace_path))
    assert r.returncode == 3, r.stdout + r.stderr
    rep = json.loads(report_path.read_text())
    s = rep["safety"]
    assert s["estop"] is True and rep["exit_code"] == 3
    (ev,) = [e for e in s["events"] if e["kind"] == "estop"]
    assert ev["cause"] == "collision" and ev["value"] > 0 and ev["node"] == "tree.sequence[2].approach"
    assert "panda_" in ev["detail"] and "touched bar" in ev["detail"] and " N" in ev["detail"]
    assert rep["failure"]["reason"] == "ESTOP" and "collision" in rep["failure"]["message"]
    for key in ("estop", "events", "max_tcp_speed_mps", "peak_force_n", "min_human_distance_m"):
        assert key in s
    trace = read_trace(trace_path)
    assert len(trace) == rep["ticks"] and trace[-1]["estop"] is True and trace[0]["estop"] is False
    assert trace[-1]["human_distance_m"] is None  # nobody in this scene
    assert "ESTOP" in r.stdout
    # The console names the safety event too: kind, cause, when, where, what touched what. A
    # collision has no limit: no value is printed before the detail (which has the normal force).
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("  1 x estop (collision), first at t="))
    assert f"in tree.sequence[2].approach: {ev['detail']}" in line and line.endswith(" N"), line
    assert "touched bar, normal force" in line and "body" not in line and "against" not in line, line


def test_collision_with_a_scene_object_is_printed_with_its_name(write_task):
    """A joint move swings the hand into a tall bottle that stands in its sweep: the e-stop's line on
    the console names the link and the bottle by their names, with the contact's normal force, and
    no pybullet body id nor a value without a limit ('2.06;')."""
    scene = write_task("scene: s\nobjects:\n  - {name: bottle, category: bottle, shape: cylinder, radius_m: 0.04, "
                       "height_m: 0.45, mass_kg: 0.5, position_m: [0.42, -0.2]}\n", name="bottle.yaml")
    task = write_task(textwrap.dedent(f"""\
        task: swing_into_bottle
        scene: {scene}
        plugins: [{PLUGIN}]
        tree:
          swing: {{joint: 0, delta_rad: -0.9, speed_frac: 0.4}}
        """))
    report_path = task.parent / "r.json"
    r = run_cli("run", str(task), "--no-log", "--quiet", "--report", str(report_path))
    assert r.returncode == 3, r.stdout + r.stderr
    (ev,) = [e for e in json.loads(report_path.read_text())["safety"]["events"] if e["kind"] == "estop"]
    assert ev["cause"] == "collision" and ev["value"] > 0.5
    assert ev["detail"] == f"panda_hand touched bottle, normal force {ev['value']:.1f} N"
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("  1 x estop (collision), first at t="))
    assert line.endswith(f" in tree.swing: panda_hand touched bottle, normal force {ev['value']:.1f} N"), line
    assert f"{ev['value']:.3g};" not in line and "body" not in line, line
    # The failure message (the event as text) has no value against a limit either.
    failure = next(ln for ln in r.stdout.splitlines() if ln.startswith("failure: "))
    assert failure.startswith("failure: tree.swing: ESTOP: estop: collision at t=") and "touched bottle," in failure


def test_estop_fails_every_running_motion_and_the_arm_holds(write_task):
    t = write_task(textwrap.dedent(f"""\
        task: two_motions
        scene: {SIM}/table_cup_obstacle.yaml
        plugins: [{PLUGIN}]
        tree:
          sequence:
            - selector:
                on_failure: [ESTOP]
                children:
                  - parallel:
                      policy: success_on_all
                      children:
                        - sequence:
        """) + indent(PICK, 16)
        + " " * 16 + "- hold_still: {}\n"
        + " " * 10 + "- reset_estop: {timeout_s: 1.0}\n")
    probe = StepProbe()
    r = run_task(bt_manip.load_task(t), seed=0, observers=[probe])
    assert r["exit_code"] == 3
    estop_fails = {f["node"] for f in r["failures"] if f["reason"] == "ESTOP"}
    assert any(n.endswith("approach") for n in estop_fails) and any(n.endswith("hold_still") for n in estop_fails)
    # reset_estop waited 1 s and gave up: the finger still touches the bar. (The report's failure
    # is the latched stop itself.)
    f = r["failures"][-1]
    assert f["reason"] == "ESTOP_NOT_CLEARED" and "still touching bar" in f["message"]
    assert r["failure"]["reason"] == "ESTOP"
    # Stop category 2: from the stop on the arm holds where it was.
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    after = np.array([row["tcp"] for row in probe.rows if row["t"] > ev["sim_time_s"]])
    assert len(after) > 200
    assert np.linalg.norm(after - after[0], axis=1).max() < 0.002


def test_reset_after_the_cause_is_gone_and_exit_code_0(tmp_path):
    """pick_cup_recover in the push scene: the hand comes within 0.1 m (latched stop), pushes the held
    arm (it yields, the force stays under 60 N), leaves; the scene's operator presses reset 2 s after
    the stop and every second after: refused while the person is within 0.3 m, accepted once they
    are beyond; the tree (reset_estop waiting for it) tries again and lifts the cup. Exit 0."""
    probe = StepProbe()
    r = run_task(bt_manip.load_task(TASKS / "pick_cup_recover.yaml"), seed=0, scene=SIM / "table_cup_push.yaml",
                 observers=[probe])
    assert r["exit_code"] == 0 and r["success"], r["failure"]
    s = r["safety"]
    assert s["estop"] is False and s["estop_resets"] == 1
    kinds = [e["kind"] for e in s["events"]]
    estop, reset = s["events"][kinds.index("estop")], s["events"][kinds.index("reset")]
    assert estop["cause"] == "human_distance" and reset["cause"] == "human_distance"
    assert reset["detail"].startswith("acknowledged by scripted operator")
    refused = [e for e in s["events"] if e["kind"] == "reset_refused"]
    assert len(refused) >= 2 and all("cause still present: person at" in e["detail"] for e in refused)
    # The operator's presses: 2 s after the stop, then every 1 s (the last one accepted).
    presses = [e["sim_time_s"] for e in refused] + [reset["sim_time_s"]]
    assert presses[0] == pytest.approx(estop["sim_time_s"] + 2.0, abs=0.01)
    assert np.diff(presses) == pytest.approx(np.ones(len(presses) - 1), abs=0.01)
    assert "compliance" in kinds[kinds.index("estop"):kinds.index("reset")]  # yielded while stopped
    assert s["peak_force_n"] <= 60.0
    # Reset only once the cause was gone: nobody within 0.3 m at the reset, and someone within
    # 0.3 m for a good while before it, when it was not reset.
    at = min(probe.rows, key=lambda row: abs(row["t"] - reset["sim_time_s"]))
    assert at["d"] is None or at["d"] >= 0.3
    waiting = [row for row in probe.rows if estop["sim_time_s"] < row["t"] < reset["sim_time_s"]]
    assert all(row["estop"] for row in waiting)
    assert sum(1 for row in waiting if row["d"] is not None and row["d"] < 0.3) > 240
    assert any(f["reason"] == "ESTOP" for f in r["failures"])


def test_reset_estop_without_a_stop_succeeds_at_once(write_task):
    t = write_task(f"task: r\nscene: {SIM}/table_cup.yaml\ntree:\n  reset_estop: {{}}\n")
    r = run_task(bt_manip.load_task(t))
    assert r["exit_code"] == 0 and r["ticks"] == 1
