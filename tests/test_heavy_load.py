"""Heavy loads within the Panda's 3 kg rated payload, on the real plant.

A 5 x 8 x 8 cm box at (0.5, 0), picked from the top across its 5 cm side with a 40 N grip and lifted
10 cm. Two things used to go wrong with such a box:

* closing, the finger that landed first (the hand a millimetre off the box's centre) pushed the box
  alone with both finger motors: a box too heavy to slide was jammed against the table and tipped
  onto the finger, and the wrist read 50-55 N whatever the box weighed -- compliance (over 50 N)
  before anything was held;
* the held box's inertia, read by the wrist as force, drove the compliant arm's yield: a 2.75 kg
  box shook at a growing amplitude and latched an e-stop at 79.5 N in lift.

A person pushing on the hand must still be felt as before, with the 3 kg box in it.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.runner import run_task

from .conftest import ROOT
from .safety_helpers import StepProbe, yield_along_push

PLUGIN = ROOT / "tests" / "safety_plugin.py"
G = 9.81


def box_scene(write_task, mass_kg: float, humans: str = "") -> str:
    return str(write_task(textwrap.dedent(f"""\
        scene: heavy_box
        objects:
          - name: box
            category: box
            shape: box
            size_m: [0.05, 0.08, 0.08]
            mass_kg: {mass_kg}
            position_m: [0.5, 0.0]
        """) + humans, name="box.yaml"))


def pick_task(write_task, scene: str, mass_kg: float, safety: str = "{}", then: str = ""):
    return bt_manip.load_task(write_task(textwrap.dedent(f"""\
        task: heavy_box
        scene: {scene}
        plugins: [{PLUGIN}]
        safety: {safety}
        tree:
          sequence:
            - detect_object: {{target: box, output: "{{box}}"}}
            - plan_grasp:    {{object: "{{box}}", output: "{{grasps}}", mass_kg: {mass_kg}, grip_force_n: 40}}
            - approach:      {{grasp: "{{grasps}}", standoff_m: 0.10}}
            - close_gripper: {{max_force_n: 40}}
            - lift:          {{height_m: 0.10}}
        """) + then, name="task.yaml"))


@pytest.mark.parametrize("mass_kg", [1.0, 2.5, 3.0])
def test_a_box_within_the_rated_payload_is_picked_and_lifted_without_a_force_event(write_task, mass_kg):
    probe = StepProbe()
    r = run_task(pick_task(write_task, box_scene(write_task, mass_kg), mass_kg), seed=0, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    s = r["safety"]
    # No compliance, no protective stop, no e-stop: nothing pushed on the arm.
    assert not s["estop"] and s["events"] == [], s["events"]
    assert s["peak_force_n"] < 25.0  # was 50-55 N (and 79.5 N at 2.75 kg)
    # Lifted 10 cm (ground truth): the arm did not yield on the way (a yield had raised it 11-14 mm).
    box = r["objects"]["box"]
    assert box["position_m"][2] - box["initial_position_m"][2] == pytest.approx(0.10, abs=0.003)
    # Rising at constant speed (4-6 cm up) the wrist carries the box's whole weight, and the
    # monitor leaves it out. (Speeding up and slowing down at 0.5 m/s^2 adds m a, 1.5 N at 3 kg.)
    z_grasp = probe.final["tcp"][2] - 0.10
    cruise = [row for row in probe.rows
              if row["raw_z"] > 0.5 * mass_kg * G and 0.04 < row["tcp"][2] - z_grasp < 0.06]
    assert len(cruise) > 20
    assert np.median([row["raw_z"] for row in cruise]) == pytest.approx(mass_kg * G, rel=0.03)
    assert max(row["force"] for row in cruise) < 1.0


PUSHER = """\
humans:
  - name: pusher
    start_m: [1.6, -1.6]
    height_m: 1.75
    path:
      - {wait_s: 6.0}
      - {walk_to_m: [0.45, -0.72], speed_mps: 1.2}
      - {push: tcp, speed_mps: 0.15, depth_m: 0.12, force_rate_nps: 40, max_force_n: 120, hold_s: 2.0}
      - {walk_to_m: [2.5, -2.4], speed_mps: 1.2}
"""
HOLD = "    - hold_for_handover: {duration_s: 9.0, partner: pusher}\n"


def test_a_push_on_the_hand_holding_3_kg_is_still_felt_and_yielded_to(write_task):
    """The 3 kg box lifted, the arm held for a handover (the hand may be touched), and a person
    pushes the box in the hand sideways with a rising force (40 N/s, up to 120 N), as in the push
    tests of test_safety_force: over the 40 N limit the arm turns compliant and yields along the
    push, and the force stays under the 60 N e-stop level. (With the box's inertia driving the
    yield the force went from 40 N to an e-stop at 60.7 N in 30 ms.)"""
    probe = StepProbe()
    t = pick_task(write_task, box_scene(write_task, 3.0, PUSHER), 3.0, "{max_force_n: 40}", HOLD)
    r = run_task(t, seed=0, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    s = r["safety"]
    assert not s["estop"]
    assert s["min_human_distance_m"] < 0.01  # the hand touched the box
    comp = [e for e in s["events"] if e["kind"] == "compliance"]
    assert comp and comp[0]["value"] > 40.0 and comp[0]["limit"] == 40.0
    assert comp[0]["node"] == "tree.sequence[5].hold_for_handover"
    assert any(e["kind"] == "compliance_end" for e in s["events"])
    assert 40.0 < s["peak_force_n"] <= 60.0
    # Yielded along the push, far.
    yield_along_push(probe)


def test_a_push_on_the_hand_holding_3_kg_stops_a_stiff_arm(write_task):
    """The same push against the stiff preset (2000 N/m), which gives way too little: the force
    reaches 1.5 x 40 N and latches the e-stop, in the hold."""
    t = pick_task(write_task, box_scene(write_task, 3.0, PUSHER), 3.0, "{max_force_n: 40, impedance: stiff}", HOLD)
    r = run_task(t, seed=0)
    assert r["exit_code"] == 3
    estop = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert estop["cause"] == "force" and estop["limit"] == 60.0 and estop["value"] > 60.0
    assert estop["node"] == "tree.sequence[5].hold_for_handover"
    assert any(e["kind"] == "compliance" and e["sim_time_s"] < estop["sim_time_s"] for e in r["safety"]["events"])
