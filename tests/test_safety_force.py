"""Force limiting with compliance, the handover exception, reaction within one step, grip and weight.

The pushing hand of ``sim/table_cup_push.yaml`` pushes the robot's hand sideways with a force that
rises while the robot does not give way. A test leaf holds the arm with the monitor's handover flag
set (as the handover skill does) and names the pusher as the handover partner, so their hand may
come within the e-stop distance and force limits govern.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import ROOT, SIM
from .safety_helpers import PICK, StepProbe, indent, yield_along_push

PLUGIN = ROOT / "tests" / "safety_plugin.py"


def hold_task(write_task, safety: str, duration_s: float = 9.0, move_m: float = 0.0, name="hold.yaml",
              partner: str = "pusher"):
    return write_task(textwrap.dedent(f"""\
        task: hold
        scene: {SIM}/table_cup.yaml
        plugins: [{PLUGIN}]
        safety: {safety}
        tree:
          hold_for_handover: {{duration_s: {duration_s}, move_m: {move_m}, partner: {partner}}}
        """), name=name)


def test_push_during_a_handover_hold_yields_along_the_push(write_task):
    probe = StepProbe()
    r = run_task(bt_manip.load_task(hold_task(write_task, "{max_force_n: 40}")), seed=0,
                 scene=SIM / "table_cup_push.yaml", observers=[probe])
    s = r["safety"]
    assert r["exit_code"] == 0, r["failure"]
    assert not s["estop"]
    assert s["min_human_distance_m"] < 0.01  # the hand touched the robot: no distance e-stop while holding
    kinds = [e["kind"] for e in s["events"]]
    assert "compliance" in kinds and "compliance_end" in kinds
    comp = next(e for e in s["events"] if e["kind"] == "compliance")
    assert comp["value"] > 40.0 and comp["limit"] == 40.0
    # Compliance keeps the filtered force under the 60 N e-stop level though the hand pushes harder
    # against a robot that does not give way (40 N/s, up to 120 N).
    assert 40.0 < s["peak_force_n"] <= 60.0
    # The arm yielded along the push, and did not come back toward the person: once the push was
    # over it held where it had been pushed to (the hold's speed cap is zero).
    far = yield_along_push(probe)
    tcp = probe.series("tcp")
    assert np.linalg.norm((tcp[-1] - tcp[0]) - far) < 0.02
    assert r["safety"]["speed_violation_steps"] == 0 and r["safety"]["link_speed_violation_steps"] == 0


def test_force_estop_within_one_physics_step_of_the_filtered_crossing(write_task):
    """A stiff arm (2000 N/m) with a 20 N limit gives way too little: the force reaches 1.5 x 20 N
    and the e-stop latches at the very step the filtered signal crosses 30 N."""
    probe = StepProbe()
    r = run_task(bt_manip.load_task(hold_task(write_task, "{max_force_n: 20, impedance: stiff}")), seed=0,
                 scene=SIM / "table_cup_push.yaml", observers=[probe])
    assert r["exit_code"] == 3
    ev = r["safety"]["events"]
    estop = next(e for e in ev if e["kind"] == "estop")
    assert estop["cause"] == "force" and estop["limit"] == 30.0 and estop["value"] > 30.0
    assert estop["node"] == "tree.hold_for_handover"
    assert r["failure"]["reason"] == "ESTOP" and r["failure"]["node"] == "tree.hold_for_handover"
    rows = probe.rows
    i = next(k for k, row in enumerate(rows) if row["force"] > 30.0)
    assert rows[i]["t"] == pytest.approx(estop["sim_time_s"], abs=1e-9)  # same step
    assert rows[i]["halted"] and not rows[i - 1]["halted"]  # the arm holds from the next control step
    assert any(e["kind"] == "compliance" and e["sim_time_s"] < estop["sim_time_s"] for e in ev)


def test_handover_hold_keeps_the_arm_still_even_when_a_move_is_commanded(write_task):
    probe = StepProbe()
    r = run_task(bt_manip.load_task(hold_task(write_task, "{}", duration_s=1.0, move_m=0.05, partner="null")), seed=0,
                 observers=[probe])
    assert r["exit_code"] == 0
    held = [row for row in probe.rows if row["hold"]]
    assert len(held) > 200
    tcp = np.array([row["tcp"] for row in held])
    assert np.linalg.norm(tcp - tcp[0], axis=1).max() < 0.001
    assert max(row["speed"] for row in held) < 0.005


def test_distance_estop_without_the_handover_hold(write_task):
    """The same push with no handover hold: the hand within 0.1 m latches the e-stop first; the held
    arm still yields to the push, so the force stays under 1.5 x max_force_n."""
    t = write_task(textwrap.dedent(f"""\
        task: still
        scene: {SIM}/table_cup.yaml
        plugins: [{PLUGIN}]
        safety: {{max_force_n: 40}}
        tree:
          hold_still: {{}}
        """))
    r = run_task(bt_manip.load_task(t), seed=0, scene=SIM / "table_cup_push.yaml")
    assert r["exit_code"] == 3
    ev = r["safety"]["events"][[e["kind"] for e in r["safety"]["events"]].index("estop")]
    assert ev["cause"] == "human_distance" and ev["value"] < 0.1 and ev["limit"] == 0.1
    # The person by name and body part (the scene's 'pusher'), the robot by link; no body ids.
    assert ev["detail"].startswith("pusher's ") and " to panda_" in ev["detail"] and "body" not in ev["detail"]
    assert ev["node"] == "tree.hold_still"


def test_grip_force_never_exceeds_the_task_limit(write_task):
    t = write_task(textwrap.dedent(f"""\
        task: squeeze
        scene: {SIM}/table_cup.yaml
        plugins: [{PLUGIN}]
        safety: {{max_grip_force_n: 15}}
        tree:
          sequence:
            - detect_object: {{target: cup, output: "{{cup}}"}}
            - plan_grasp:    {{object: "{{cup}}", output: "{{grasps}}"}}
            - approach:      {{grasp: "{{grasps}}", standoff_m: 0.10}}
            - squeeze:       {{force_n: 60, duration_s: 0.6}}
        """))
    probe = StepProbe()
    r = run_task(bt_manip.load_task(t), seed=0, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    fingers = np.array([row["fingers"] for row in probe.rows])
    assert 10.0 < fingers.max() <= 15.0 + 1e-6  # squeezing the cup, at the task's 15 N, not 60 N


def test_held_object_weight_is_compensated(write_task):
    scene = write_task(textwrap.dedent("""\
        scene: heavy_cup
        objects:
          - name: cup
            category: cup
            shape: cylinder
            radius_m: 0.035
            height_m: 0.10
            mass_kg: 1.0
            region: {x_m: [0.5, 0.55], y_m: [-0.05, 0.05]}
        """), name="heavy.yaml")
    t = write_task(f"task: heavy\nscene: {scene}\ntree:\n  sequence:\n" + indent(PICK, 4))
    probe = StepProbe()
    r = run_task(bt_manip.load_task(t), seed=0, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    # While the 1 kg cup hangs in the fingers the sensor reads its 9.8 N weight more than at the
    # tare, which the monitor does not count as an external force.
    hanging = [row for row in probe.rows if row["raw_z"] > 9.0]
    assert len(hanging) > 100
    assert max(row["force"] for row in hanging) < 2.0  # ~1 N left: the hand and cup accelerating
    assert r["safety"]["events"] == []
