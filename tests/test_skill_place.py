"""``place`` on the real plant: heavy loads set down where the wrist feels the surface, and the
arm failing to follow the lowering.

The held object's height is read from the plant's ground truth, at every physics step, by an
observer of the test; the skill itself knows only the wrist force and its own arm."""

from __future__ import annotations

import math

import pybullet as p
import pytest

from bt_manip.runner import run_task
from bt_manip.skills.place import Place

from .test_skill_reasons import reasons, scene, task

TABLE_Z = 0.625
#: A box 5 x 8 x 8 cm; plan_grasp takes it from the top across its 5 cm.
BOX = ("{name: box, category: box, shape: box, size_m: [0.05, 0.08, 0.08], mass_kg: %s, friction: 1.0, "
       "position_m: [0.5, 0.0]}")
BOX_REST_Z = TABLE_Z + 0.04  # its centre when it stands on the table


def tilt_deg(obj) -> float:
    x, y, _, _ = obj["orientation_xyzw"]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))


class Release:
    """Observer: the held object's height (ground truth) at the first physics step the fingers no
    longer hold it, and the place node's last message."""

    def __init__(self, name: str):
        self.name = name
        self.z_release: float | None = None

    def on_start(self, run):
        self.place = next(n for n in run.tree.root.iterate() if isinstance(n, Place))
        pl = run.plant
        body = pl.objects[self.name].body
        self.was_held = False

        def hook(plant):
            held = plant.grasped_body() == body
            if self.was_held and not held and self.z_release is None:
                self.z_release = p.getBasePositionAndOrientation(body, physicsClientId=plant.client)[0][2]
            self.was_held = self.was_held or held

        pl.step_hooks.append(hook)

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        self.message = self.place.feedback_message


@pytest.mark.parametrize("mass_kg", [1.5, 2.5, 3.0])
def test_heavy_box_is_set_down_not_dropped(write_task, mass_kg):
    """Boxes of 1.5, 2.5 and 3 kg (3 kg: the Panda's rated payload) are lowered onto the table and
    let go once they stand on it.

    Starting the slow last centimetre accelerates the box and the hand down: the wrist then carries
    less, (m + 1 kg) x the servo's 0.5-0.7 m/s^2, so the contact baseline is taken at constant
    speed (a baseline taken while the fast phase's stop still rang "felt" the table 1 cm above it).
    Against the table the position servo presses with what the grip's friction bears within one
    step (~110 N with 3 kg); the descent stops at the first such step, so that the safety
    monitor's filtered force stays far from its 50 N limit (waiting a second step let it cross the
    limit at some contact phases: the arm yielded, lifted the box 7 mm, and it was let go there).
    tests/test_numerics.py moves that phase on purpose."""
    s = scene(write_task, BOX % mass_kg)
    watch = Release("box")
    r = run_task(task(write_task, s, """\
        - detect_object: {target: box, output: "{b}"}
        - plan_grasp:    {object: "{b}", output: "{grasps}"}
        - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
        - close_gripper: {max_force_n: 40}
        - lift:          {height_m: 0.1}
        - place:         {grasp: "{grasp}"}
        """), observers=[watch])
    assert r["exit_code"] == 0, r["failure"]
    assert r["failures"] == [] and not r["safety"]["estop"]
    m = watch.message
    assert m.startswith("placed [contact at t="), m
    gap_mm = float(m.split(", ")[1].split(" mm from the expected surface")[0])
    assert abs(gap_mm) < 2.0, m  # felt at the table, not 1 cm above it
    # Let go standing on the table: it did not fall.
    assert watch.z_release is not None and abs(watch.z_release - BOX_REST_Z) < 0.001, watch.z_release
    box = r["objects"]["box"]
    assert abs(box["position_m"][2] - BOX_REST_Z) < 0.0005
    assert tilt_deg(box) < 1


#: A 12 x 12 x 3 cm foam pad (pybullet soft contact: stiffness N/m, damping N s/m), fixed to the
#: table and not reported by the camera's segmentation.
PAD_URDF = """\
<?xml version="1.0"?>
<robot name="pad">
  <link name="pad">
    <contact><lateral_friction value="1.0"/><stiffness value="%s"/><damping value="100"/></contact>
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><box size="0.12 0.12 0.03"/></geometry></visual>
    <collision><geometry><box size="0.12 0.12 0.03"/></geometry></collision>
  </link>
</robot>
"""
PAD_TOP_Z = TABLE_Z + 0.03
SPOT = (0.5, -0.15)


def run_onto_pad(write_task, stiffness_npm: float, safety: str = "max_force_n: 40") -> tuple[dict, Release]:
    write_task(PAD_URDF % stiffness_npm, "pad.urdf")
    s = scene(write_task,
              "{name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, "
              "position_m: [0.5, 0.1]}",
              "{name: pad, shape: urdf, urdf: pad.urdf, fixed: true, perceived: false, footprint_m: 0.08, "
              f"z_offset_m: 0.015, position_m: [{SPOT[0]}, {SPOT[1]}]}}")
    watch = Release("cup")
    r = run_task(task(write_task, s, """\
        - detect_object: {target: cup, output: "{cup}"}
        - plan_grasp:    {object: "{cup}", output: "{grasps}"}
        - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
        - close_gripper: {max_force_n: 40}
        - lift:          {height_m: 0.08}
        - transport:     {grasp: "{grasp}", position_m: [%s, %s], hover_m: 0.08}
        - place:         {grasp: "{grasp}"}
        """ % SPOT, extra=f"safety: {{{safety}}}\n"), observers=[watch])
    return r, watch


def test_place_tracking_when_an_unseen_foam_pad_pushes_back_past_the_force_limit(write_task):
    """The cup is put down where a 3 cm foam pad lies that the camera does not report: place expects
    the table and lowers fast to 1 cm above it, 2 cm into the pad. The pad pushes back with 5000 N/m;
    at 40 N (the task's force limit) the safety layer makes the arm yield and holds the move, and
    when the push has eased the move goes on and presses again. The arm never gets within the 2 mm
    tolerance of the path's end, and after 1 s of settling time between the yields the move fails.
    The grip (40 N, 80 N of friction) holds the cup, and the pad's give keeps the force far from
    the e-stop's 60 N (peak 43.9 N). A softer pad (1000 N/m) gives way under the same limit: the arm
    gets there, feels the pad, and sets the cup down on it."""
    r, watch = run_onto_pad(write_task, 5000)
    assert r["exit_code"] == 1 and reasons(r) == [("place", "TRACKING")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[6].place"
    m = r["failure"]["message"]
    assert m.startswith("lowering: TCP did not follow (error ") and m.endswith(" mm)"), m
    err_mm = float(m.split("(error ")[1].split(" mm")[0])
    assert err_mm > 10.0  # far outside the 2 mm tolerance: short of the pad-top by the arm's yield
    # No e-stop: the arm yielded at the limit again and again (compliance, a protective stop, its
    # end, resume), below the e-stop's 1.5 x 40 N.
    sf = r["safety"]
    assert not sf["estop"] and sf["peak_force_n"] < 60.0
    kinds = [e["kind"] for e in sf["events"]]
    assert kinds.count("compliance") >= 3 and set(kinds) <= {"compliance", "protective_stop", "compliance_end", "resume"}
    # The cup is still in the fingers, upright, over the spot, above the pad: never let go.
    assert watch.z_release is None
    cup = r["objects"]["cup"]
    assert abs(cup["position_m"][0] - SPOT[0]) < 0.01 and abs(cup["position_m"][1] - SPOT[1]) < 0.01
    assert cup["position_m"][2] - 0.05 > PAD_TOP_Z - 0.005 and tilt_deg(cup) < 3

    r, watch = run_onto_pad(write_task, 1000)
    assert r["exit_code"] == 0 and r["failures"] == [], r["failure"]
    assert not r["safety"]["estop"]
    assert watch.message.startswith("placed [contact at t="), watch.message
    cup = r["objects"]["cup"]  # standing on the pad, sunk into it a little
    assert abs(cup["position_m"][0] - SPOT[0]) < 0.01 and abs(cup["position_m"][1] - SPOT[1]) < 0.01
    assert PAD_TOP_Z - 0.015 < cup["position_m"][2] - 0.05 < PAD_TOP_Z and tilt_deg(cup) < 3


def test_blocked_when_the_arm_keeps_yielding_to_the_pad_longer_than_the_patience(write_task):
    """The stiff impedance preset against a 3000 N/m pad: the arm yields and stays yielding (it does
    not spring back as the compliant preset does), so the protective stop lasts. Past the task's
    patience (1 s here) the place fails with BLOCKED, naming the force limit; no person is in the
    scene, so it is not HUMAN_BLOCKING, and no e-stop: the force stays under 1.5 x 40 N (peak
    45.3 N measured; against the 5000 N/m pad the peak was 57-58 N, too near the e-stop)."""
    r, _ = run_onto_pad(write_task, 3000, "max_force_n: 40, impedance: stiff, human_patience_s: 1.0")
    assert r["exit_code"] == 1 and reasons(r) == [("place", "BLOCKED")], r["failure"]
    m = r["failure"]["message"]
    assert m.startswith("yielding to a force above 40 N for 1.0 s, longer than the patience of 1.0 s"), m
    s = r["safety"]
    assert not s["estop"] and s["peak_force_n"] < 52.0
    kinds = [(e["kind"], e["cause"]) for e in s["events"]]
    assert ("compliance", "force") in kinds and ("protective_stop", "force") in kinds, kinds
    cup = r["objects"]["cup"]  # still held above the pad
    assert cup["position_m"][2] - 0.05 > PAD_TOP_Z - 0.005 and tilt_deg(cup) < 3
