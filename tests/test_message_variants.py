"""The failure messages a skill gives for one reason in different situations, each on the real plant.

test_skill_reasons covers each reason once; a reason often has several messages (a slip before or
after the grip settled, a tracking failure in one phase or another). Each test here builds the
physical cause of one message and asserts the reason, the message and what happened in the world,
against a run that differs in one thing and succeeds.

Not covered: handover's SLIPPED while it settles ("left the fingers before any pull"). The person
who takes the object reaches only once it has been held still for 0.2 s after the robot offers
it, and from outside the distance at which the arm stops for them; the window closes 0.3 s after
the offer (measured: the fastest reach allowed, 2 m/s, no delay, the hand at rest as near as the
arm could still come to it, 0.47 m: reach 0.2 s, pull 0.43 s after the offer). Nothing else in
the plant moves an object held still in the fingers.
"""

from __future__ import annotations

import math

import numpy as np
import py_trees

from bt_manip.plant.geometry import top_down_quat
from bt_manip.runner import run_task
from bt_manip.types import Grasp

from .test_skill_reasons import BAR_PICK, CUP, PICK, _GraspAndWrist, reasons, scene, task, tilt_deg


class _Fingers(_GraspAndWrist):
    """_GraspAndWrist that also records, at the end, the opening, the finger motors' forces and the
    names of the bodies each finger touches. With no grasp (None), the task picks its own."""

    def on_start(self, run):
        if self.grasp is None:
            self.plant = run.plant
        else:
            super().on_start(run)

    def on_end(self, run, report):
        super().on_end(run, report)
        pl = self.plant
        self.width_m = pl.arm.gripper_width()
        self.finger_forces_n = pl.arm.finger_forces()
        self.left, self.right = ({pl.body_name(b) for b in side} for side in pl.finger_contacts())


class _LastFrame:
    """Observer: at the end, the pixels of ``name`` in the last camera frame and the estimate in ``key``."""

    def __init__(self, name: str, key: str):
        self.name, self.key = name, key

    def on_start(self, run):
        self.plant, self.ns = run.plant, run.ctx.namespace

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        f = self.plant.last_frame
        self.pixels = int((f.segmentation == f.instance_of(self.name)).sum())
        bb = py_trees.blackboard.Blackboard
        self.estimate = bb.get(f"{self.ns}/{self.key}") if bb.exists(f"{self.ns}/{self.key}") else None


# -- detect_object ------------------------------------------------------------------------------------
def test_detect_object_too_few_pixels_for_a_small_peg_at_a_low_resolution(write_task):
    """A peg 12 mm across and 12 mm tall, 1 m from the camera: at 320 x 240 a pixel there is ~3 mm,
    and the peg covers a handful of pixels, fewer than the fit needs. The same peg seen at
    1280 x 960 covers enough of them and is found where it stands."""
    peg = ("{name: peg, category: cylinder, shape: cylinder, radius_m: 0.006, height_m: 0.012, mass_kg: 0.01, "
           "position_m: [0.5, 0.0]}")
    runs = {}
    for w, h in ((320, 240), (1280, 960)):
        watch = _LastFrame("peg", "p")
        s = scene(write_task, peg, extra=f"camera: {{width_px: {w}, height_px: {h}}}\n")
        runs[w] = (run_task(task(write_task, s, '- detect_object: {target: peg, output: "{p}"}\n'),
                            observers=[watch]), watch)
    r, watch = runs[320]
    assert r["exit_code"] == 1 and reasons(r) == [("detect_object", "NO_OBJECT")], r["failure"]
    m = r["failure"]["message"]
    # Seen (so not "not in view"), but with fewer pixels than the fit's 30.
    assert 0 < watch.pixels < 30 and watch.estimate is None
    assert m.startswith(f"'peg': too few pixels to fit ({watch.pixels} px; 30 with depth needed) (frame at t="), m
    r, watch = runs[1280]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert watch.pixels > 100 and watch.estimate.n_points >= 30
    assert np.linalg.norm(np.subtract(watch.estimate.position_m[:2], [0.5, 0.0])) < 0.003


# -- close_gripper ------------------------------------------------------------------------------------
BOX = "{name: %s, category: box, shape: box, size_m: [%s, 0.05, 0.1], mass_kg: %s, position_m: [%s, 0.0]}"


def test_close_gripper_stalled_on_two_boxes_side_by_side(write_task):
    """Two 30 mm boxes standing side by side, touching, gripped as one across both: each finger
    closes on a different box, the pair is squeezed together and the fingers stall at 60 mm with no
    one object between both (NO_CONTACT). One 60 mm box in their place is held and lifted."""
    # Fingers closing along world x, over the seam between the boxes (x = 0.45).
    grasp = Grasp((0.45, 0.0, 0.695), tuple(top_down_quat(0.0)), 0.06, (0, 0, -1.0), 1.0, "top", "box_a")
    steps = """\
        - approach:      {grasp: "{grasp}", standoff_m: 0.08}
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.05}
        """
    runs = {}
    for label, objs in (("pair", (BOX % ("box_a", 0.03, 0.2, 0.435), BOX % ("box_b", 0.03, 0.2, 0.465))),
                        ("one", (BOX % ("box_a", 0.06, 0.4, 0.45),))):
        watch = _Fingers(grasp)
        t = task(write_task, scene(write_task, *objs), steps, extra="blackboard: {grasp: null}\n")
        runs[label] = (run_task(t, observers=[watch]), watch)
    r, watch = runs["pair"]
    assert r["exit_code"] == 1 and reasons(r) == [("close_gripper", "NO_CONTACT")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[1].close_gripper"
    m = r["failure"]["message"]
    assert m.startswith("fingers stalled at ") and m.endswith(
        " mm without one object between both (left finger on box_b, right finger on box_a)"), m
    width_mm = float(m.split("stalled at ")[1].split(" mm")[0])
    assert abs(width_mm - 60.0) < 1.5 and abs(watch.width_m * 1000 - width_mm) < 0.2
    # Squeezed with the full 20 N, each finger on its own box; both still stand where they stood.
    assert watch.left == {"box_b"} and watch.right == {"box_a"}
    assert min(watch.finger_forces_n) > 19.5
    for name in ("box_a", "box_b"):
        o = r["objects"][name]
        assert np.linalg.norm(np.subtract(o["position_m"], o["initial_position_m"])) < 0.002
    assert not r["safety"]["estop"] and r["safety"]["events"] == []
    r, watch = runs["one"]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    o = r["objects"]["box_a"]
    assert abs(o["position_m"][2] - o["initial_position_m"][2] - 0.05) < 0.003


def test_close_gripper_slipped_after_the_grip_settled_when_regripped_too_lightly(write_task):
    """A 0.5 kg cup (friction 1) is picked with 20 N and lifted 10 cm; then the gripper is closed
    again with 2.3 N: the two pads' friction (2 x 2.3 N) is just under the cup's 4.9 N weight. The
    cup barely moves while the grip settles, then slides down out of the fingers, within the
    second's hold. Re-gripped with 3 N (6 N of friction), the cup stays in the fingers."""
    cup = ("{name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.5, "
           "position_m: [0.5, 0.0]}")
    runs = {}
    for force in (2.3, 3.0):
        watch = _Fingers(None)
        r = run_task(task(write_task, scene(write_task, cup), PICK, f"""\
            - close_gripper: {{max_force_n: 20}}
            - lift:          {{height_m: 0.1}}
            - close_gripper: {{max_force_n: {force}, hold_s: 1.0}}
            """), observers=[watch])
        runs[force] = (r, watch)
    r, watch = runs[2.3]
    assert r["exit_code"] == 1 and reasons(r) == [("close_gripper", "SLIPPED")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[5].close_gripper"
    m = r["failure"]["message"]
    assert m.startswith("cup left the fingers ") and " s after the grip settled (width " in m, m
    after_s = float(m.split("left the fingers ")[1].split(" s")[0])
    w0, w1 = (float(v) for v in m.split("(width ")[1].removesuffix(" mm)").split(" -> "))
    assert 0.0 < after_s < 1.0  # within the hold
    assert abs(w0 - 71.5) < 1.0 and w0 - w1 > 2.0  # settled on the cup, then closing on air
    assert watch.left == watch.right == set()
    cup_z = r["objects"]["cup"]["position_m"][2] - r["objects"]["cup"]["initial_position_m"][2]
    assert cup_z < 0.1 - 0.03  # below where it was held: it slid out and is falling
    r, watch = runs[3.0]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert watch.left == watch.right == {"cup"} and abs(watch.width_m - 0.0715) < 0.001
    cup_z = r["objects"]["cup"]["position_m"][2] - r["objects"]["cup"]["initial_position_m"][2]
    assert abs(cup_z - 0.1) < 0.002



def test_close_gripper_slid_out_before_the_grip_settled_or_squeezed_out_while_closing(write_task):
    """Two ways an object between the fingers is lost before the grip settles, told apart by how far
    the fingers closed while both touched it. The 0.5 kg cup of the test above, picked with 20 N
    and lifted 10 cm, gripped again with 1 N (2 N of friction against its 4.9 N weight): as the grip
    loosens the fingers open to 72 mm on it and it slides down out of them at that opening, onto the
    table; then they close on air. A slippery cup (friction 0.3) closed on along a chord 28 mm off
    its axis: both fingers touch it from 61 mm and close on after it for tens of millimetres as the
    squeeze pushes it out sideways."""
    cup = ("{name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: %s, friction: %s, "
           "position_m: [0.5, 0.0]}")
    watch = _Fingers(None)
    r = run_task(task(write_task, scene(write_task, cup % (0.5, 1.0)), PICK, """\
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.1}
        - close_gripper: {max_force_n: 1.0, hold_s: 1.0}
        """), observers=[watch])
    assert r["exit_code"] == 1 and reasons(r) == [("close_gripper", "SLIPPED")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[5].close_gripper"
    m = r["failure"]["message"]
    assert m.startswith("cup slid out of the fingers before the grip settled: it left them at "), m
    left_mm = float(m.split("left them at ")[1].split(" mm")[0])
    closed_mm = float(m.split("closed on by ")[1].split(" mm")[0])
    final_mm = float(m.split("then they closed to ")[1].split(" mm")[0])
    assert 71.0 < left_mm < 73.0 and closed_mm < 2.0  # at the cup's width, not closing on it
    assert final_mm < 2.0 and abs(watch.width_m * 1000 - final_mm) < 0.5
    assert watch.left == watch.right == set()
    c = r["objects"]["cup"]  # dropped onto the table, upright, about where it was picked up
    assert abs(c["position_m"][2] - c["initial_position_m"][2]) < 0.003 and tilt_deg(c) < 5
    assert np.linalg.norm(np.subtract(c["position_m"][:2], c["initial_position_m"][:2])) < 0.005

    grasp = Grasp((0.5, 0.028, 0.695), tuple(top_down_quat(0.0)), 0.07, (0, 0, -1.0), 1.0, "top", "cup")
    watch = _Fingers(grasp)
    r = run_task(task(write_task, scene(write_task, cup % (0.2, 0.3)), """\
        - approach:      {grasp: "{grasp}", standoff_m: 0.08}
        - close_gripper: {max_force_n: 20}
        """, extra="blackboard: {grasp: null}\n"), observers=[watch])
    assert r["exit_code"] == 1 and reasons(r) == [("close_gripper", "SLIPPED")], r["failure"]
    m = r["failure"]["message"]
    assert m.startswith("cup was squeezed out from between the fingers: they closed on by "), m
    closed_mm = float(m.split("closed on by ")[1].split(" mm")[0])
    w0, w1 = (float(v) for v in m.split("(")[1].split(" mm)")[0].split(" -> "))
    assert closed_mm > 10.0 and abs(w0 - w1 - closed_mm) < 0.11 and w0 < 70.0  # the chord is narrower than the cup
    assert float(m.split("then to ")[1].split(" mm")[0]) < 2.0 and watch.width_m < 0.002
    c = r["objects"]["cup"]  # pushed aside, away from the fingers' closing line
    assert np.linalg.norm(np.subtract(c["position_m"][:2], c["initial_position_m"][:2])) > 0.01


def test_close_gripper_slipped_squeezing_out_when_a_ball_is_regripped_too_lightly(write_task):
    """A 0.5 kg ball (pybullet_data's sphere_small, 60 mm), picked at its equator with 3 N and lifted
    10 cm, is gripped again with 2.3 N: the pads' friction is just under its weight. It barely moves
    while the grip settles, then slides down; the contacts move above its equator, the fingers
    close on after it, and the squeeze pushes it further out (SLIPPED, squeezing out, the ball
    still between both fingers). Gripped again with 3 N, it stays where it was held."""
    ball = ("{name: ball, category: object, shape: urdf, urdf: sphere_small.urdf, footprint_m: 0.03, "
            "z_offset_m: 0.03, mass_kg: 0.5, position_m: [0.5, 0.0]}")
    # The TCP at the ball's centre, fingers closing along world x.
    grasp = Grasp((0.5, 0.0, 0.655), tuple(top_down_quat(0.0)), 0.06, (0, 0, -1.0), 1.0, "top", "ball",
                  meta={"object_in_tcp_m": (0.0, 0.0, 0.03), "support_z_m": 0.625})
    runs = {}
    for force in (2.3, 3.0):
        watch = _Fingers(grasp)
        r = run_task(task(write_task, scene(write_task, ball), f"""\
            - approach:      {{grasp: "{{grasp}}", standoff_m: 0.08}}
            - close_gripper: {{max_force_n: 3}}
            - lift:          {{height_m: 0.1}}
            - close_gripper: {{max_force_n: {force}, hold_s: 2.0}}
            """, extra="blackboard: {grasp: null}\n"), observers=[watch])
        runs[force] = (r, watch)
    r, watch = runs[2.3]
    assert r["exit_code"] == 1 and reasons(r) == [("close_gripper", "SLIPPED")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[3].close_gripper"
    m = r["failure"]["message"]
    assert m.startswith("ball is squeezing out: the fingers closed on by ") and m.endswith(
        " mm after the grip settled"), m
    closed_mm = float(m.split("closed on by ")[1].split(" mm")[0])
    assert closed_mm > 2.0  # slip_width_m
    # Still between both fingers, which have closed on by that much from the 62 mm they held it at.
    assert watch.left == watch.right == {"ball"}
    assert abs(watch.width_m * 1000 - (62.0 - closed_mm)) < 0.5
    dz = r["objects"]["ball"]["position_m"][2] - r["objects"]["ball"]["initial_position_m"][2]
    assert 0.05 < dz < 0.1 - 0.005  # slid down from where it was held, not dropped yet
    r, watch = runs[3.0]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert watch.left == watch.right == {"ball"} and abs(watch.width_m - 0.062) < 0.0005
    dz = r["objects"]["ball"]["position_m"][2] - r["objects"]["ball"]["initial_position_m"][2]
    assert abs(dz - 0.1) < 0.002

# -- move_home ----------------------------------------------------------------------------------------
def test_move_home_tracking_while_rising_with_an_off_centre_load(write_task):
    """The 8 kg bar of test_skill_reasons' lift test (20 x 4 x 10 cm, along x), gripped 7 cm from its
    centre with the offset along the lever of panda_joint6: move_home first rises straight up to
    its safe height, at 3 cm/s, and the wrist, past its 12 Nm, sags; the TCP ends centimetres short
    of the rise (its tolerance: 1 cm), with no force event. Gripped at its centre, the bar rises
    and goes home."""
    from bt_manip.plant.panda import MAX_TORQUE_NM, Q_HOME

    bar = ("{name: bar, category: box, shape: box, size_m: [0.2, 0.04, 0.1], mass_kg: 8, friction: 3.0, "
           "position_m: [%s, 0.0]}")
    grasp = Grasp((0.33, 0.0, 0.695), tuple(top_down_quat(-math.pi / 2)), 0.04, (0, 0, -1.0), 1.0, "top", "bar",
                  meta={"object_in_tcp_m": (0.0, 0.0, 0.07), "support_z_m": 0.625})
    runs = {}
    for label, x in (("off centre", 0.40), ("centred", 0.33)):
        watch = _GraspAndWrist(grasp)
        t = task(write_task, scene(write_task, bar % x), BAR_PICK, "- move_home: {speed_mps: 0.03, safe_height_m: 0.17}\n",
                 extra="blackboard: {grasp: null}\n")
        runs[label] = (run_task(t, observers=[watch]), watch)
    r, watch = runs["off centre"]
    assert r["exit_code"] == 1 and reasons(r) == [("move_home", "TRACKING")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[2].move_home"
    m = r["failure"]["message"]
    assert m.startswith("rising: TCP did not reach the goal (error ") and m.endswith(" mm)"), m
    assert float(m.split("(error ")[1].split(" mm")[0]) > 20.0  # twice the rise's tolerance
    assert abs(watch.wrist_torque_nm) > MAX_TORQUE_NM[5] - 0.1  # the wrist at its torque limit
    b = r["objects"]["bar"]  # held, raised, tilted with the sagging hand
    assert b["position_m"][2] - b["initial_position_m"][2] > 0.05 and tilt_deg(b) > 2
    assert not r["safety"]["estop"] and r["safety"]["events"] == [] and r["safety"]["peak_force_n"] < 40
    r, watch = runs["centred"]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert float(np.max(np.abs(watch.q - np.array(Q_HOME)))) < 0.01
    b = r["objects"]["bar"]
    assert b["position_m"][2] - b["initial_position_m"][2] > 0.2 and tilt_deg(b) < 1


# -- handover -----------------------------------------------------------------------------------------
PARTNER = """\
handover_partner:
  rest_position_m: %s
  pull_direction: %s
  reach_radius_m: 2.0
  reach_speed_mps: %s
  delay_s: 0.3
  pull_force_n: 16
  ramp_s: 0.2
"""


class _Handover:
    """Observer: at the end, the TCP, the arm's last commanded pose (and whether the arm can reach
    it), which fingers touch ``obj`` and the handover partner's state."""

    def __init__(self, obj: str):
        self.obj = obj

    def on_start(self, run):
        self.plant = run.plant

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        pl = self.plant
        arm = pl.arm
        self.tcp = arm.tcp_pose()[0]
        self.cmd = arm.cmd_pos.copy()
        self.cmd_reachable = arm.reachable(arm.cmd_pos, arm.cmd_orn)[0]
        body = pl.objects[self.obj].body
        self.touching = tuple(body in side for side in pl.finger_contacts())
        self.partner = pl.partner.report()


def test_handover_stops_when_the_held_cup_catches_on_an_unseen_rail(write_task):
    """Offered 40 cm along -y, the cup is carried across 3 cm above the handover height: its bottom
    2 cm below the top of an 8 cm rail the camera does not know of. What the arm carries counts as
    the arm: the held cup touching the rail is a collision, an emergency stop naming the pair, before
    the rail can pull the cup out of the grip. Without the rail the cup gets there and the person
    takes it."""
    steps = """\
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.03}
        - handover:      {grasp: "{grasp}", position_m: [0.5, -0.3, 0.655], pull_direction: [0, -1, 0], timeout_s: 3}
        """
    partner = PARTNER % ("[0.5, -1.0, 0.9]", "[0.0, -1.0, 0.0]", 0.5)
    rail = "obstacles: [{name: rail, center_m: [0.5, -0.1, 0.665], size_m: [0.3, 0.02, 0.08]}]\n"
    runs = {}
    for label, extra in (("rail", partner + rail), ("clear", partner)):
        watch = _Handover("cup")
        r = run_task(task(write_task, scene(write_task, CUP % (0.5, 0.1), extra=extra), PICK, steps), observers=[watch])
        runs[label] = (r, watch)
    r, watch = runs["rail"]
    assert r["exit_code"] == 3 and reasons(r) == [("handover", "ESTOP")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[5].handover"
    ev = r["safety"]["events"][0]
    assert ev["cause"] == "collision" and ev["detail"].startswith("cup (held) touched rail, normal force "), ev
    # Stopped at the rail's near side (y -0.09), short of the person, who never reached.
    cup = r["objects"]["cup"]
    assert cup["position_m"][1] > -0.09 and watch.partner["state"] == "rest"
    r, watch = runs["clear"]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert watch.partner["caught"] and r["objects"]["cup"]["position_m"][1] < -0.8


def test_handover_back_off_out_of_reach_is_refused_before_moving(write_task):
    """The person stands beside the robot's base and pulls the offered cup towards themselves,
    diagonally back towards the robot's side; the robot is to back off away from the person,
    outward. With retreat_m 0.4 the back-off pose is 0.88 m from the base, past what the arm reaches
    with the hand pointing down: handover refuses before moving, with IK_UNREACHABLE, as for its
    other poses (before, it handed the cup over and then failed to back off, TRACKING, with no
    error given). Backing off 0.1 m, it gets there.

    This test used to be handover's TRACKING while backing off; with the back-off checked like the
    other poses, to the tolerance a move settles to, no back-off that passes the check was found to
    fail: here retreat_m 0.280 ends 2.0 mm off its goal and succeeds and 0.282 is refused (IK error
    2.2 mm); with the check's former 3 mm, 0.283 and 0.284 passed it and failed with 2.3 and 2.8 mm.
    A back-off passing 5.5-10 cm from the base's axis (offered at x 0.055-0.1 m, y 0.2 m, pulled
    along +y, backing off 0.4 m) succeeded; nearer the axis it is refused. A force cannot hold back
    the empty hand either: by the safety rules an unseen obstacle in the way is a collision stop,
    and a person near enough to push it, once the handover hold has ended, an e-stop."""
    steps = """\
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.05}
        - handover:      {grasp: "{grasp}", position_m: [0.6, -0.3, 0.7], pull_direction: [-0.7071, -0.7071, 0],
                          timeout_s: 3, retreat_m: %s}
        """
    partner = PARTNER % ("[-0.6, -1.5, 0.9]", "[-0.7071, -0.7071, 0.0]", 2.0)
    runs = {}
    for retreat in (0.4, 0.1):
        watch = _Handover("cup")
        s = scene(write_task, CUP % (0.55, -0.2), extra=partner)
        runs[retreat] = (run_task(task(write_task, s, PICK, steps % retreat), observers=[watch]), watch)
    r, watch = runs[0.4]
    assert r["exit_code"] == 1 and reasons(r) == [("handover", "IK_UNREACHABLE")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[5].handover"
    m = r["failure"]["message"]
    assert m.startswith("back-off pose [") and "] is out of reach (IK " in m, m
    back = np.array([float(v) for v in m.split("[")[1].split("]")[0].split(",")])
    # 0.4 m from the handover pose's TCP away from the person, 3 cm up: 0.88 m from the base.
    assert np.linalg.norm(back[:2]) > 0.85 and abs(back[2] - (0.7 + 0.07 + 0.03)) < 0.002
    # Refused before moving: the cup is still in the fingers where the lift left it; nobody reached.
    assert watch.touching == (True, True) and watch.partner["state"] == "rest" and not watch.partner["caught"]
    cup = r["objects"]["cup"]
    assert abs(cup["position_m"][2] - cup["initial_position_m"][2] - 0.05) < 0.003
    assert np.linalg.norm(watch.tcp - watch.cmd) < 0.002 and not r["safety"]["estop"]
    r, watch = runs[0.1]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert watch.partner["caught"] and watch.cmd_reachable
    assert np.linalg.norm(watch.tcp - watch.cmd) < 0.002


# -- place --------------------------------------------------------------------------------------------
class _FingerPoints(_Fingers):
    """_Fingers that also records the contact points of each finger with ``obj``: (finger link,
    distance m, normal force N)."""

    def __init__(self, grasp, obj: str):
        super().__init__(grasp)
        self.obj = obj

    def on_end(self, run, report):
        import pybullet as p

        super().on_end(run, report)
        pl = self.plant
        self.points = [(pt[3], pt[8], pt[9]) for pt in p.getContactPoints(
            bodyA=pl.robot, bodyB=pl.objects[self.obj].body, physicsClientId=pl.client)]


def test_place_timeout_when_the_open_fingers_cannot_clear_a_box_as_wide_as_the_stroke(write_task):
    """A 77 mm box (the widest whose top the open fingers clear on the way down), set down on the
    table and released: the fingers open to their full 80 mm stroke, and the pads stay 0.3-0.4 mm
    from its sides, within the safety monitor's touch distance (0.5 mm), pressing on nothing.
    place counts a touch as the monitor does, so for it the fingers still touch the box; it gives
    up after 2 s. (At the full stroke it does not refuse up front: there is no wider opening to
    ask for.) A 76 mm box is set down and left: its pads end 0.6-0.9 mm away, still within
    pybullet's contact margin, reported as contact points at a positive distance with 0 N, and not
    touching (before place used the monitor's rule it timed out there too)."""
    steps = """\
        - approach:      {grasp: "{grasp}", standoff_m: 0.08}
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.05}
        - place:         {grasp: "{grasp}"}
        """
    runs = {}
    for width in (0.077, 0.076):
        runs[width] = run_box_place(write_task, width, steps)
    r, watch = runs[0.077]
    assert r["exit_code"] == 1 and reasons(r) == [("place", "TIMEOUT")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[3].place"
    m = r["failure"]["message"]
    assert m.startswith("the fingers still touch the object after opening (") and m.endswith(" N)"), m
    assert float(m.split("(")[1].split(" mm")[0]) > 79.5 and watch.width_m > 0.0795  # fully open
    nearest_mm = float(m.split("nearest finger point ")[1].split(" mm")[0])
    assert 0.0 < nearest_mm <= 0.5 and m.endswith(" mm from it, 0.0 N)"), m
    assert watch.left == watch.right == {"box"}
    # Every finger point within the touch distance of the box, none pushing.
    assert {link for link, _, _ in watch.points} == {9, 10}
    assert all(0.0 < d < 0.0005 and f == 0.0 for _, d, f in watch.points), watch.points
    assert abs(min(d for _, d, _ in watch.points) * 1000 - nearest_mm) < 0.01
    b = r["objects"]["box"]  # set down upright where it was picked up
    assert abs(b["position_m"][2] - b["initial_position_m"][2]) < 0.002 and tilt_deg(b) < 1
    assert not r["safety"]["estop"]
    r, watch = runs[0.076]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    # pybullet still reports both pads as contact points with the box: beyond the touch distance,
    # within its contact margin, and with no force.
    assert watch.left == watch.right == {"box"}
    assert {link for link, _, _ in watch.points} == {9, 10}
    assert all(0.0005 < d < 0.002 and f == 0.0 for _, d, f in watch.points), watch.points
    b = r["objects"]["box"]
    assert abs(b["position_m"][2] - b["initial_position_m"][2]) < 0.002 and tilt_deg(b) < 1
    assert not r["safety"]["estop"]


def run_box_place(write_task, width: float, steps: str):
    """Pick a box ``width`` m across (5 x ``width`` x 10 cm, 0.2 kg) with a top grasp across its
    width and run ``steps``; returns (report, _FingerPoints watch)."""
    box = ("{name: box, category: box, shape: box, size_m: [0.05, %s, 0.1], mass_kg: 0.2, "
           "position_m: [0.5, 0.0]}") % width
    # Fingers closing along world y, across the box's width.
    grasp = Grasp((0.5, 0.0, 0.695), tuple(top_down_quat(math.pi / 2)), width, (0, 0, -1.0), 1.0, "top", "box",
                  meta={"object_in_tcp_m": (0.0, 0.0, 0.07), "support_z_m": 0.625})
    watch = _FingerPoints(grasp, "box")
    t = task(write_task, scene(write_task, box), steps, extra="blackboard: {grasp: null}\n")
    return run_task(t, observers=[watch]), watch


def test_place_no_place_when_the_opening_asked_for_would_not_clear_the_box(write_task):
    """A 70 mm box held with 20 N (the fingers at 70.9 mm, each pad 0.68 mm into it), to be placed
    with open_width_m 65 mm: opening to that would squeeze it with the full 40 N grip (measured
    before the refusal: 2 s at 40 N, 69.6 mm, then "the fingers still touch the object after
    opening"). place refuses before moving (NO_PLACE): the box stays in the hand as it was held.
    Each pad moves by half of the change of the opening, so it needs more than 73.2 mm to end more
    than 0.5 mm off the box (measured without the refusal: at 73.0 mm the pads ended 0.37 mm away
    and it timed out); with open_width_m 73.5 mm the box is set down and left."""
    steps = """\
        - approach:      {grasp: "{grasp}", standoff_m: 0.08}
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.05}
        - place:         {grasp: "{grasp}", open_width_m: %s}
        """
    runs = {ow: run_box_place(write_task, 0.07, steps % ow) for ow in (0.065, 0.0735)}
    r, watch = runs[0.065]
    assert r["exit_code"] == 1 and reasons(r) == [("place", "NO_PLACE")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[3].place"
    m = r["failure"]["message"]
    assert m.startswith("the fingers are at ") and " mm on box; open_width_m 65.0 mm would not open them off it " \
        "(more than " in m and m.endswith(" mm would)"), m
    held_mm = float(m.split("the fingers are at ")[1].split(" mm")[0])
    need_mm = float(m.split("(more than ")[1].split(" mm")[0])
    assert abs(held_mm - watch.width_m * 1000) < 0.1 and 70.0 < held_mm < 71.5
    assert 73.0 < need_mm < 73.5
    # Not squeezed: the fingers hold it with the 20 N of close_gripper, not the 40 N of a release.
    assert watch.left == watch.right == {"box"}
    assert all(abs(f - 20.0) < 0.5 for f in watch.finger_forces_n), watch.finger_forces_n
    b = r["objects"]["box"]  # still up where the lift left it: not lowered
    assert abs(b["position_m"][2] - b["initial_position_m"][2] - 0.05) < 0.003
    r, watch = runs[0.0735]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert all(d > 0.0005 and f == 0.0 for _, d, f in watch.points), watch.points
    b = r["objects"]["box"]
    assert abs(b["position_m"][2] - b["initial_position_m"][2]) < 0.002 and tilt_deg(b) < 1
