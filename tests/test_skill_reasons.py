"""Failure reasons of the skills and conditions on the real plant, one genuine cause each.

Each test builds the situation that makes a skill fail (an object cut by the image border, a tray
under a lid, a full tray, a pose out of the arm's reach, nothing between the fingers, a time budget
too short, a load off its centre that the wrist cannot carry, a box that jams across the open
fingers, a person who pulls across the fingers or down) and asserts the reason, the message and
what happened in the world, mostly against a run that differs in that one thing and succeeds.
Several refusals share one pick through a ``selector`` with ``on_failure``: it moves on only on the
listed reasons, so a skill failing for any other reason fails the run.

Not covered here: place's TRACKING. A lowering blocked by something is stopped by the force rules
first (measured: a cup lowered into the table, told of a surface 4.5 cm too low: compliance at
55 N, emergency stop at 92 N). Its lowering is a vertical move at the orientation the object was
carried in, so the wrist's load is the one it carried it with: the one lowering found to fail
had a load at the wrist's limit, where the outcome turns on fractions of a Nm (the 8 kg bar of the
lift test 5.5 cm off its centre: lifted, then lowering: TCP did not follow, 18.2 mm; 5.0 and
5.8 cm off: the lift already fails, with 5.3 and 14.9 mm): no margin a test could rely on.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import py_trees
import pybullet as p

import bt_manip
from bt_manip.runner import run_task

CUP = ("{name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, "
       "position_m: [%s, %s]}")
TRAY = ("{name: tray, category: tray, shape: urdf, urdf: tray/traybox.urdf, scale: 0.5, fixed: true, "
        "footprint_m: 0.17, position_m: [0.45, -0.28]}")

PICK = """\
- detect_object: {target: cup, output: "{cup}"}
- plan_grasp:    {object: "{cup}", output: "{grasps}"}
- approach:      {grasp: "{grasps}", chosen: "{grasp}"}
"""


def scene(write_task, *objects: str, extra: str = "") -> str:
    body = "".join(f"  - {o}\n" for o in objects)
    return str(write_task(f"scene: s\n{extra}objects:\n{body}", "scene.yaml"))


def task(write_task, scene_path: str, *steps: str, extra: str = ""):
    body = textwrap.indent("".join(textwrap.dedent(s) for s in steps), "    ")
    return bt_manip.load_task(write_task(f"task: t\nscene: {scene_path}\n{extra}tree:\n  sequence:\n{body}"))


def reasons(report) -> list[tuple[str, str]]:
    return [(f["kind"], f["reason"]) for f in report["failures"]]


def tilt_deg(obj) -> float:
    x, y, _, _ = obj["orientation_xyzw"]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))


# -- conditions and decorators ----------------------------------------------------------------------
def test_check_failed_and_no_value(write_task):
    r = run_task(bt_manip.load_task(write_task("""\
        task: t
        tree:
          sequence:
            - set_value: {key: "{x}", value: 2}
            - check: {key: "{x}", op: eq, value: 1}
        """)))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "CHECK_FAILED"
    assert r["failure"]["message"] == "{x} = 2 == 1: false"
    # The branch that would have written the key did not run: nothing to compare.
    r = run_task(bt_manip.load_task(write_task("""\
        task: t
        tree:
          sequence:
            - selector:
                - success
                - set_value: {key: "{x}", value: 1}
            - check: {key: "{x}", op: eq, value: 1}
        """)))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NO_VALUE"
    assert r["failure"]["kind"] == "check" and "has not been written yet" in r["failure"]["message"]


def test_force_failure_on_the_plant(write_task):
    s = scene(write_task, CUP % (0.5, 0.0))
    # The child really succeeds (the gripper opens): the decorator turns that into FORCED_FAILURE.
    r = run_task(task(write_task, s, "- force_failure: {child: {open_gripper: {width_m: 0.05}}}\n"))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "FORCED_FAILURE"
    assert r["failure"]["kind"] == "force_failure"
    # A failing child keeps its own reason: closing on air is NO_CONTACT.
    r = run_task(task(write_task, s, "- force_failure: {child: {close_gripper: {max_force_n: 10}}}\n"))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NO_CONTACT"


# -- perception ---------------------------------------------------------------------------------------
def test_detect_object_uncertain_when_cut_by_the_image_border(write_task):
    # A narrow camera (20 deg) sees y within about +-0.2 m at the cups: cup_b is half out of the image.
    s = scene(write_task, CUP.replace("cup,", "cup_a,", 1) % (0.45, 0.05),
              CUP.replace("cup,", "cup_b,", 1) % (0.45, 0.22), extra="camera: {vertical_fov_deg: 20}\n")
    r = run_task(task(write_task, s, """\
        - detect_object: {target: cup_a, output: "{a}"}
        - detect_object: {target: cup_b, output: "{b}"}
        """))
    assert r["exit_code"] == 1 and reasons(r) == [("detect_object", "UNCERTAIN")]
    f = r["failure"]
    assert f["node"] == "tree.sequence[1].detect_object"
    assert f["message"].startswith("cup_b: position uncertainty") and " above 10 mm (" in f["message"]
    assert f["message"].endswith(" points; cut by the image border)"), f["message"]
    assert r["ticks"] == 1  # one frame each, within the tick


# -- plan_place ---------------------------------------------------------------------------------------
def test_plan_place_no_container_under_a_lid_and_refusals_without_a_grasp(write_task):
    # A board over the tray hides it from the camera; the cup is only approached, never closed on.
    s = scene(write_task, CUP % (0.5, 0.15), TRAY,
              extra="obstacles: [{name: lid, center_m: [0.55, -0.28, 0.725], size_m: [0.6, 0.5, 0.01]}]\n")
    r = run_task(task(write_task, s, PICK, """\
        - selector:
            on_failure: [SLIPPED, NO_CONTAINER]
            children:
              - transport:  {grasp: "{grasp}", position_m: [0.5, -0.1]}
              - handover:   {grasp: "{grasp}", position_m: [0.5, 0.0, 0.8], pull_direction: [0, -1, 0]}
              - plan_place: {container: tray, object: "{cup}", grasp: "{grasp}", output: "{spot}"}
              - sequence:
                  - close_gripper: {max_force_n: 20}
                  - lift: {height_m: 0.05}
        """))
    assert r["exit_code"] == 0, r["failure"]
    assert reasons(r) == [("transport", "SLIPPED"), ("handover", "SLIPPED"), ("plan_place", "NO_CONTAINER")]
    msgs = [f["message"] for f in r["failures"]]
    assert msgs[0] == msgs[1] == "nothing is held between the fingers"
    assert msgs[2] == "container 'tray' is not in view"
    cup = r["objects"]["cup"]  # the refusals moved nothing; the pick after them lifted the cup
    assert np.linalg.norm(np.subtract(cup["position_m"][:2], cup["initial_position_m"][:2])) < 0.01
    assert cup["position_m"][2] - cup["initial_position_m"][2] > 0.04


def test_plan_place_no_place_in_a_full_tray(write_task):
    box = ("{name: box, category: box, shape: box, size_m: [0.16, 0.12, 0.05], mass_kg: 0.3, "
           "position_m: [0.45, -0.28]}")
    s = scene(write_task, CUP % (0.5, 0.15), TRAY, box)
    r = run_task(task(write_task, s, PICK,
                      '- plan_place: {container: tray, object: "{cup}", grasp: "{grasp}", output: "{spot}"}\n'))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NO_PLACE"
    m = r["failure"]["message"]
    assert m.startswith("no free spot for 'cup' (radius 0.035 m") and "in 'tray'" in m
    # The box's points are the obstacles that fill the floor.
    n_points = int(m.split(" points of other objects")[0].rsplit(", ", 1)[1])
    assert n_points > 500


# -- motion skills holding a cup ------------------------------------------------------------------
def test_refusals_and_timeouts_while_holding_then_place(write_task):
    """One pick, then each skill refuses for its own reason; finally the cup is put down and the arm
    goes home."""
    # Far out on the table: the arm has little room above the cup.
    s = scene(write_task, CUP % (0.65, 0.2))
    r = run_task(task(write_task, s, PICK, """\
        - close_gripper: {max_force_n: 20}
        - lift: {height_m: 0.05}
        - selector:
            on_failure: [IK_UNREACHABLE, TIMEOUT]
            children:
              - lift:      {height_m: 0.5}
              - move_home: {safe_height_m: 0.6}
              - place:     {grasp: "{grasp}", surface_z_m: 0.05}
              - handover:  {grasp: "{grasp}", position_m: [1.1, 0.0, 0.8], pull_direction: [0, -1, 0]}
              - move_home: {timeout_s: 0.2}
              - place:     {grasp: "{grasp}", timeout_s: 0.3}
              - sequence:
                  - place: {grasp: "{grasp}"}
                  - retreat: {distance_m: 0.1}
                  - move_home
        """))
    assert r["exit_code"] == 0, r["failure"]
    assert reasons(r) == [("lift", "IK_UNREACHABLE"), ("move_home", "IK_UNREACHABLE"), ("place", "IK_UNREACHABLE"), ("handover", "IK_UNREACHABLE"),
                          ("move_home", "TIMEOUT"), ("place", "TIMEOUT")]
    m = [f["message"] for f in r["failures"]]
    assert m[0].startswith("lift top pose [") and "is out of reach" in m[0]
    assert m[1].startswith("safe height pose [") and "is out of reach" in m[1]
    assert m[2].startswith("lowest place pose [") and "is out of reach" in m[2]
    assert "handover pose [1.1" in m[3] and "is out of reach" in m[3], m[3]
    # each gives both IK errors and which is over its tolerance (move_home's rise: 10 mm, 2.9 deg)
    from .test_skill_ik_messages import ik_errors

    assert ik_errors(m[0])[0] in ("position", "both") and ik_errors(m[1], 10.0, 2.9)[0] in ("position", "both")
    assert ik_errors(m[2])[1] > 100 and ik_errors(m[3])[1] > 100  # far out of reach: position
    assert m[4] == "home joint move not done after 0.2 s"
    assert m[5] == "place not done after 0.3 s (state fast)"
    # The refusals did not drop the cup: it was carried through them and set down upright, where
    # it was picked up.
    cup = r["objects"]["cup"]
    assert abs(cup["position_m"][2] - cup["initial_position_m"][2]) < 0.003
    assert np.linalg.norm(np.subtract(cup["position_m"][:2], cup["initial_position_m"][:2])) < 0.01
    assert tilt_deg(cup) < 3
    assert not r["safety"]["estop"]


def test_fallback_after_a_timeout_is_not_cancelled_by_the_finished_child(write_task):
    """move_home TIMEOUT, then a fallback move_home: it gets home in one go.

    The selector stops its failed first child again once the fallback runs; a finished skill must
    not cancel the arm's motion then (it used to, and the fallback waited for its own timeout)."""
    s = scene(write_task, CUP % (0.5, 0.1))
    r = run_task(task(write_task, s, """\
        - retreat: {distance_m: 0.1, direction: [0, 1, 0]}
        - selector:
            - move_home: {timeout_s: 0.2}
            - move_home: {timeout_s: 5}
        - move_home: {timeout_s: 0.1}
        """))
    assert r["exit_code"] == 0, r["failure"]
    assert reasons(r) == [("move_home", "TIMEOUT")]
    assert r["failures"][0]["message"] == "home joint move not done after 0.2 s"
    # The last move_home finds the arm at the home angles already: it succeeds at once.
    assert r["sim_time_s"] < 6


class TableContacts:
    """Observer: the largest normal force (N) of each robot link on the table, over the run."""

    def on_start(self, run):
        self.plant = run.plant
        self.force_by_link: dict[int, float] = {}

    def on_tick(self, run):
        pl = self.plant
        for pt in p.getContactPoints(bodyA=pl.robot, bodyB=pl.table, physicsClientId=pl.client):
            self.force_by_link[pt[3]] = max(self.force_by_link.get(pt[3], 0.0), float(pt[9]))

    def on_end(self, run, report):
        self.grasp = py_trees.blackboard.Blackboard.get(f"{run.ctx.namespace}/grasp")


def test_forearm_landing_on_the_table_is_a_collision_estop(write_task):
    """A side grasp high on a tall bottle far out: the forearm hangs below the hand. Backing off
    straight down, the forearm lands on the table while the fingers are still in the air.

    Only the hand and fingers may touch the surface a grasp target stands on: the wrist sensor
    feels nothing of a forearm contact, and before this rule the arm pressed panda_link5 on the
    table with up to ~450 N (the retreat then failed with TRACKING, no stop). Now the first touch
    latches a collision stop naming the link and the table."""
    bottle = ("{name: bottle, category: bottle, shape: cylinder, radius_m: 0.03, height_m: 0.5, mass_kg: 0.4, "
              "position_m: [0.7, 0.0]}")
    s = scene(write_task, bottle)
    watch = TableContacts()
    r = run_task(task(write_task, s, """\
        - detect_object: {target: bottle, output: "{b}"}
        - plan_grasp:    {object: "{b}", output: "{grasps}"}
        - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
        - retreat:       {direction: [0, 0, -1], distance_m: 0.28}
        """), observers=[watch])
    assert watch.grasp.kind == "side"
    assert r["exit_code"] == 3 and r["failure"]["reason"] == "ESTOP", r["failure"]
    assert r["failure"]["kind"] == "retreat"
    assert r["safety"]["estop"] is True
    (ev,) = [e for e in r["safety"]["events"] if e["kind"] == "estop"]
    assert ev["cause"] == "collision"
    assert ev["detail"].startswith(("panda_link4 ", "panda_link5 ", "panda_link6 ", "panda_link7 "))
    assert "touched table" in ev["detail"]
    # Stopped at the first touch: the table never carried a real press.
    assert watch.force_by_link and set(watch.force_by_link) <= {4, 5, 6, 7}, watch.force_by_link
    assert max(watch.force_by_link.values()) < 100.0
    b = r["objects"]["bottle"]  # the open fingers never pushed it
    assert tilt_deg(b) < 3
    assert np.linalg.norm(np.subtract(b["position_m"][:2], b["initial_position_m"][:2])) < 0.005


def test_transport_stops_when_the_held_cup_catches_on_an_unseen_rail(write_task):
    """Carried low toward the robot, the cup's bottom catches on a 4 cm rail the camera does not know
    of. What the arm carries counts as the arm: the held cup touching the rail is a collision, an
    e-stop naming the pair, before the cup is pulled out of the grip (it stays in the fingers)."""
    s = scene(write_task, CUP % (0.5, 0.1),
              extra="obstacles: [{name: rail, center_m: [0.35, 0.1, 0.645], size_m: [0.02, 0.3, 0.04]}]\n")
    r = run_task(task(write_task, s, PICK, """\
        - close_gripper: {max_force_n: 20}
        - lift: {height_m: 0.03}
        - transport: {grasp: "{grasp}", position_m: [0.25, 0.1], carry_height_m: 0.0, hover_m: 0.0}
        """))
    assert r["exit_code"] == 3 and r["failure"]["reason"] == "ESTOP", r["failure"]
    assert r["failure"]["node"].endswith("transport")
    ev = next(e for e in r["safety"]["events"] if e["kind"] == "estop")
    assert ev["cause"] == "collision" and ev["detail"].startswith("cup (held) touched rail, normal force ")
    cup = r["objects"]["cup"]  # stopped at the rail, far from the target
    assert cup["position_m"][0] > 0.34 and cup["position_m"][0] - 0.25 > 0.08


class _GraspAndWrist:
    """Observer: writes a hand-made top grasp to ``{grasp}`` before the first tick; at the end,
    records the arm's joint angles, the TCP position and the torque of the wrist joint (panda_joint6)."""

    def __init__(self, grasp):
        self.grasp = grasp

    def on_start(self, run):
        self.plant = run.plant
        py_trees.blackboard.Blackboard.set(f"{run.ctx.namespace}/grasp", self.grasp)

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        pl = self.plant
        self.q = pl.arm.q()
        self.tcp = pl.arm.tcp_pose()[0]
        self.wrist_torque_nm = p.getJointState(pl.arm.body, 5, physicsClientId=pl.client)[3]


#: An 11 kg bar (4 x 20 x 10 cm, rubbery), lying along y; gripped across its narrow side with a
#: top grasp at (0.33, 0), its centre ``y`` m further along its length.
BAR = ("{name: bar, category: box, shape: box, size_m: [0.04, 0.2, 0.1], mass_kg: 11, friction: 3.0, "
       "position_m: [0.33, %s]}")
BAR_PICK = """\
- approach:      {grasp: "{grasp}", standoff_m: 0.08}
- close_gripper: {max_force_n: 40}
"""


def run_bar(write_task, y: float, *steps: str):
    """Pick the bar with the grasp 2 cm off its centre (``y`` = 0.02) or at it (0); returns (report, watch)."""
    from bt_manip.plant.geometry import top_down_quat
    from bt_manip.types import Grasp

    # top_down_quat(0): fingers close along world x, the TCP's x axis is world +y.
    grasp = Grasp((0.33, 0.0, 0.695), tuple(top_down_quat(0.0)), 0.04, (0, 0, -1.0), 1.0, "top", "bar")
    watch = _GraspAndWrist(grasp)
    r = run_task(task(write_task, scene(write_task, BAR % y), BAR_PICK, *steps, extra="blackboard: {grasp: null}\n"),
                 observers=[watch])
    return r, watch


def test_move_home_tracking_when_an_off_centre_load_overloads_the_wrist(write_task):
    """An 11 kg bar (4 x 20 x 10 cm, rubbery) gripped across its narrow side, 2 cm off its centre
    along its length. At the grasp the offset points sideways (+y) and loads panda_joint5; the
    joint move home turns the hand a quarter turn, and the offset then lies along the lever of
    panda_joint6: the gravity torque needed there (~13 Nm) is more than its 12 Nm motor gives. The
    wrist sags, slowly (no force limit is touched), and the arm never settles at the home angles.
    The same bar gripped at its centre goes home."""
    from bt_manip.plant.panda import MAX_TORQUE_NM, Q_HOME

    steps = """\
        - lift:      {height_m: 0.25, speed_mps: 0.03}
        - move_home: {speed_mps: 0.05}
        """
    runs = {label: run_bar(write_task, y, steps) for label, y in (("off centre", 0.02), ("centred", 0.0))}
    r, watch = runs["off centre"]
    assert r["exit_code"] == 1 and reasons(r) == [("move_home", "TRACKING")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[3].move_home"
    assert r["failure"]["message"] == "the arm did not settle at the home joint angles"
    err = np.abs(watch.q - np.array(Q_HOME))
    assert int(np.argmax(err)) == 5 and err[5] > 0.02, err  # the wrist joint, sagged
    assert abs(watch.wrist_torque_nm) > MAX_TORQUE_NM[5] - 0.1  # at its torque limit
    # Still held, high above the table, and no safety rule was touched.
    bar = r["objects"]["bar"]
    assert bar["position_m"][2] - bar["initial_position_m"][2] > 0.3
    assert not r["safety"]["estop"] and r["safety"]["events"] == [] and r["safety"]["peak_force_n"] < 20
    r, watch = runs["centred"]
    assert r["exit_code"] == 0, r["failure"]
    assert float(np.max(np.abs(watch.q - np.array(Q_HOME)))) < 0.01
    assert abs(watch.wrist_torque_nm) < MAX_TORQUE_NM[5] - 0.5


def test_handover_tracking_when_turning_to_the_pull_overloads_the_wrist(write_task):
    """The bar of the move_home test, held 2 cm off its centre, offered to a person who will pull
    along +x: the hand turns a quarter turn on the way, which brings the offset onto the lever of
    panda_joint6, past its 12 Nm. Per-step IK makes up for the sagging wrist with the other joints
    as long as it can; the arm drifts and ends short of the handover pose, with no force event.
    Gripped at its centre, the same bar gets there and is held out (nobody pulls: HANDOVER_TIMEOUT)."""
    from bt_manip.plant.panda import MAX_TORQUE_NM

    steps = """\
        - lift:     {height_m: 0.1, speed_mps: 0.03}
        - handover: {grasp: "{grasp}", position_m: [0.45, 0.0, 0.9], pull_direction: [1, 0, 0], speed_mps: 0.05,
                     timeout_s: 0.5}
        """
    runs = {label: run_bar(write_task, y, steps) for label, y in (("off centre", 0.02), ("centred", 0.0))}
    r, watch = runs["off centre"]
    assert r["exit_code"] == 1 and reasons(r) == [("handover", "TRACKING")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[3].handover"
    m = r["failure"]["message"]
    assert m.startswith("TCP did not reach the handover pose (error ") and m.endswith(" mm)"), m
    err_mm = float(m.split("(error ")[1].split(" mm")[0])
    assert err_mm > 2.0  # the arm's position tolerance
    assert abs(watch.wrist_torque_nm) > MAX_TORQUE_NM[5] - 0.1  # the wrist at its torque limit
    bar = r["objects"]["bar"]  # still held, never let go
    assert bar["position_m"][2] - bar["initial_position_m"][2] > 0.2
    assert not r["safety"]["estop"] and r["safety"]["events"] == [] and r["safety"]["peak_force_n"] < 20
    r2, watch2 = runs["centred"]
    assert r2["exit_code"] == 1 and reasons(r2) == [("handover", "HANDOVER_TIMEOUT")], r2["failure"]
    assert r2["failure"]["message"].startswith("nobody pulled within 0.5 s")
    assert abs(watch2.wrist_torque_nm) < MAX_TORQUE_NM[5] - 0.5
    # The centred bar's TCP is at the handover pose; the off-centre one stopped short of it.
    assert np.linalg.norm(watch.tcp - watch2.tcp) > 0.002


class _HandoverEnd(_GraspAndWrist):
    """Observer: writes a hand-made top grasp to ``{grasp}`` before the first tick; at the end,
    records the handover partner's state, the opening, which fingers touch ``obj`` and the
    object's yaw relative to the hand's closing axis."""

    def __init__(self, grasp, obj: str):
        super().__init__(grasp)
        self.obj = obj

    def on_end(self, run, report):
        from bt_manip.plant.geometry import quat_to_matrix
        from bt_manip.plant.panda import HAND_LINK

        pl = self.plant
        body = pl.objects[self.obj].body
        left, right = pl.finger_contacts()
        self.touching = (body in left, body in right)
        self.width_m = pl.arm.gripper_width()
        self.partner = pl.partner.report()
        self.hold = pl.safety.handover_hold
        y_hand = quat_to_matrix(p.getLinkState(pl.robot, HAND_LINK, physicsClientId=pl.client)[5])[:, 1]
        x_obj = quat_to_matrix(p.getBasePositionAndOrientation(body, physicsClientId=pl.client)[1])[:, 0]
        self.turn_deg = math.degrees(math.acos(min(1.0, abs(float(y_hand @ x_obj)))))


def test_handover_timeout_when_a_wide_box_jams_across_the_open_fingers(write_task):
    """A 76 x 50 x 100 mm box gripped across its 76 mm side (the fingers open to 80 mm: 2 mm to
    spare on each side), held out to a person who pulls at 45 deg across the fingers instead of
    along the pads. The robot feels the pull's component along the direction it expects, and lets
    go; the box, pressed against one open finger and dragged along it, turns about the vertical
    until its diagonal spans the 80 mm opening, and stays wedged between the pads, both still
    touching it, as long as the person pulls: the fingers never come free of it. The same box
    pulled straight along the pads slides out and is taken."""
    from bt_manip.plant.geometry import top_down_quat
    from bt_manip.types import Grasp

    box = ("{name: box, category: box, shape: box, size_m: [0.076, 0.05, 0.1], mass_kg: 0.2, "
           "position_m: [0.45, 0.0]}")
    partner = textwrap.dedent("""\
        handover_partner:
          rest_position_m: [0.45, -1.15, 0.95]
          pull_direction: %s
          reach_radius_m: 1.0
          reach_speed_mps: 0.5
          delay_s: 0.3
          pull_force_n: 16
          ramp_s: 0.2
        """)
    # Closing along world x; the hand's x axis (along the pads) already points at the person (-y),
    # so the hand does not turn on the way. The box's bottom is 7 cm below the TCP (TCP z is down).
    grasp = Grasp((0.45, 0.0, 0.695), tuple(top_down_quat(math.pi)), 0.076, (0, 0, -1.0), 1.0, "top", "box",
                  meta={"object_in_tcp_m": (0.0, 0.0, 0.07), "support_z_m": 0.625})
    steps = """\
        - approach:      {grasp: "{grasp}", standoff_m: 0.08}
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.1}
        - handover:      {grasp: "{grasp}", position_m: [0.45, -0.28, 0.75], pull_direction: [0, -1, 0]}
        """
    runs = {}
    for label, pull in (("across", "[0.7071, -0.7071, 0.0]"), ("along", "[0.0, -1.0, 0.0]")):
        watch = _HandoverEnd(grasp, "box")
        s = scene(write_task, box, extra=partner % pull)
        r = run_task(task(write_task, s, steps, extra="blackboard: {grasp: null}\n"), observers=[watch])
        runs[label] = (r, watch)
    r, watch = runs["across"]
    assert r["exit_code"] == 1 and reasons(r) == [("handover", "TIMEOUT")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[3].handover"
    assert r["failure"]["message"] == "the fingers still touch the object 3 s after letting go"
    # The pull was felt and the fingers opened fully; the person is still pulling, has not got it.
    part = watch.partner
    assert part["t_threshold_s"] is not None and part["t_release_s"] is None
    assert part["state"] == "pull" and not part["caught"]
    assert watch.width_m > 0.079
    assert watch.touching == (True, True)
    # Wedged: turned about the vertical until 76 cos + 50 sin of the turn spans the opening.
    turn = math.radians(watch.turn_deg)
    assert watch.turn_deg > 2.0 and 0.076 * math.cos(turn) + 0.05 * math.sin(turn) > 0.0795, watch.turn_deg
    b = r["objects"]["box"]  # still at the handover pose, not dropped: its centre 5 cm above the bottom
    assert abs(b["position_m"][2] - 0.80) < 0.01 and np.linalg.norm(np.subtract(b["position_m"][:2], [0.45, -0.28])) < 0.015
    assert watch.hold is False and not r["safety"]["estop"]
    r, watch = runs["along"]
    assert r["exit_code"] == 0 and reasons(r) == [], r["failure"]
    assert watch.partner["caught"] and watch.partner["t_release_s"] is not None
    assert watch.touching == (False, False)
    b = r["objects"]["box"]  # carried off by the person's hand towards its rest position
    assert b["position_m"][1] < -0.9


def test_lift_retreat_transport_tracking_when_an_off_centre_load_overloads_the_wrist(write_task):
    """An 8 kg bar (20 x 4 x 10 cm, rubbery) lying along x, gripped across its narrow side 7 cm
    from its centre, the hand turned so that the offset lies along the lever of panda_joint6:
    gripped at its centre the wrist needs ~8.5 Nm, 7 cm out 8 kg adds ~5.5 Nm, past the joint's
    12 Nm. Each of lift, retreat (straight up) and transport (its first phase, up to the carry
    height) raises it 10 cm at 1 cm/s: the wrist sags, per-step IK makes up with the other joints
    as long as it can, and the TCP ends centimetres from the goal, with no force event. Gripped at
    its centre the bar is lifted."""
    from bt_manip.plant.geometry import top_down_quat
    from bt_manip.plant.panda import MAX_TORQUE_NM
    from bt_manip.types import Grasp

    bar = ("{name: bar, category: box, shape: box, size_m: [0.2, 0.04, 0.1], mass_kg: 8, friction: 3.0, "
           "position_m: [%s, 0.0]}")
    # Closing along world y; the TCP's x axis is world +x, along the bar. Bottom 7 cm below the TCP.
    grasp = Grasp((0.33, 0.0, 0.695), tuple(top_down_quat(-math.pi / 2)), 0.04, (0, 0, -1.0), 1.0, "top", "bar",
                  meta={"object_in_tcp_m": (0.0, 0.0, 0.07), "support_z_m": 0.625})
    up = {"lift": ("- lift: {height_m: 0.1, speed_mps: 0.01}\n", "lifting"),
          "retreat": ("- retreat: {distance_m: 0.1, speed_mps: 0.01}\n", "retreating"),
          "transport": ('- transport: {grasp: "{grasp}", position_m: [0.33, 0.1], vertical_speed_mps: 0.01}\n',
                        "up to carry height")}

    def run(kind: str, x: float):
        watch = _GraspAndWrist(grasp)
        t = task(write_task, scene(write_task, bar % x), BAR_PICK, up[kind][0], extra="blackboard: {grasp: null}\n")
        return run_task(t, observers=[watch]), watch

    for kind, (_, label) in up.items():
        r, watch = run(kind, 0.40)
        assert r["exit_code"] == 1 and reasons(r) == [(kind, "TRACKING")], r["failure"]
        assert r["failure"]["node"] == f"tree.sequence[2].{kind}"
        m = r["failure"]["message"]
        assert m.startswith(f"{label}: TCP did not reach the goal (error ") and m.endswith(" mm)"), m
        assert float(m.split("(error ")[1].split(" mm")[0]) > 10.0
        assert abs(watch.wrist_torque_nm) > MAX_TORQUE_NM[5] - 0.1  # the wrist at its torque limit
        b = r["objects"]["bar"]  # held, raised, tilted with the sagging hand
        assert b["position_m"][2] - b["initial_position_m"][2] > 0.05 and tilt_deg(b) > 3
        assert not r["safety"]["estop"] and r["safety"]["events"] == [] and r["safety"]["peak_force_n"] < 40
    r, watch = run("lift", 0.33)
    assert r["exit_code"] == 0, r["failure"]
    b = r["objects"]["bar"]
    assert abs(b["position_m"][2] - b["initial_position_m"][2] - 0.1) < 0.003 and tilt_deg(b) < 1
    assert abs(watch.wrist_torque_nm) < MAX_TORQUE_NM[5] - 2.0


class _GraspsAndWrist(_GraspAndWrist):
    """_GraspAndWrist writing several hand-made grasps, ``{key: grasp}``, before the first tick."""

    def __init__(self, grasps: dict):
        super().__init__(None)
        self.grasps = grasps

    def on_start(self, run):
        self.plant = run.plant
        for key, g in self.grasps.items():
            py_trees.blackboard.Blackboard.set(f"{run.ctx.namespace}/{key}", g)


def test_approach_tracking_when_the_hand_still_holds_a_load_the_wrist_cannot_carry(write_task):
    """The bar of the lift test, gripped 7 cm off its centre, is still in the hand when the robot
    approaches a next grasp (narrower than the bar: the fingers, sent to 20 mm, keep squeezing it).
    The way up to the pre-grasp overloads panda_joint6 as lifting does, and the TCP ends
    centimetres short of the pre-grasp. Gripped at its centre, the bar is carried to the next grasp.

    This is the one way found for approach to fail with TRACKING: an empty arm follows every path
    planning accepts, or is stopped by the force rules first (measured: open fingers landing on a
    cup's top, compliance at 70 N, then an emergency stop at 106 N)."""
    from bt_manip.plant.geometry import top_down_quat
    from bt_manip.plant.panda import MAX_TORQUE_NM
    from bt_manip.types import Grasp

    bar = ("{name: bar, category: box, shape: box, size_m: [0.2, 0.04, 0.1], mass_kg: 8, friction: 3.0, "
           "position_m: [%s, 0.0]}")
    orn = tuple(top_down_quat(-math.pi / 2))
    grasps = {"grasp": Grasp((0.33, 0.0, 0.695), orn, 0.04, (0, 0, -1.0), 1.0, "top", "bar"),
              "next": Grasp((0.33, 0.0, 0.745), orn, 0.02, (0, 0, -1.0), 1.0, "top", "bar")}
    steps = """\
        - approach: {grasp: "{next}", standoff_m: 0.05, speed_mps: 0.01, approach_speed_mps: 0.01, open_margin_m: 0.0}
        """
    runs = {}
    for label, x in (("off centre", 0.40), ("centred", 0.33)):
        watch = _GraspsAndWrist(grasps)
        t = task(write_task, scene(write_task, bar % x), BAR_PICK, steps, extra="blackboard: {grasp: null, next: null}\n")
        runs[label] = (run_task(t, observers=[watch]), watch)
    r, watch = runs["off centre"]
    assert r["exit_code"] == 1 and reasons(r) == [("approach", "TRACKING")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[2].approach"
    m = r["failure"]["message"]
    assert m.startswith("to pre-grasp: TCP did not reach the goal (error ") and m.endswith(" mm)"), m
    assert float(m.split("(error ")[1].split(" mm")[0]) > 10.0
    assert abs(watch.wrist_torque_nm) > MAX_TORQUE_NM[5] - 0.1
    b = r["objects"]["bar"]  # still held, raised, tilted with the sagging hand
    assert b["position_m"][2] - b["initial_position_m"][2] > 0.05 and tilt_deg(b) > 3
    assert not r["safety"]["estop"] and r["safety"]["events"] == [] and r["safety"]["peak_force_n"] < 40
    r, watch = runs["centred"]
    assert r["exit_code"] == 0, r["failure"]
    assert np.linalg.norm(watch.tcp - np.array([0.33, 0.0, 0.745])) < 0.002
    b = r["objects"]["bar"]  # carried along, 5 cm above where it lay
    assert abs(b["position_m"][2] - b["initial_position_m"][2] - 0.05) < 0.003 and tilt_deg(b) < 1


def test_handover_slipped_when_the_person_pulls_the_cup_down_out_of_the_fingers(write_task):
    """The person pulls the offered cup downwards (with a 5 % component towards themselves), with
    60 N: more than the grip's friction (two pads, 20 N each, friction 1: 40 N, and the cup's 2 N
    weight). The robot feels the pull only along the direction it expects, 3 N of it, under the
    5 N threshold, so it does not let go; the cup slides down out of the fingers. Pulled the same
    way with 30 N, the cup stays in the fingers until the robot gives up waiting."""
    partner = textwrap.dedent("""\
        handover_partner:
          rest_position_m: [0.45, -1.15, 0.95]
          pull_direction: [0.0, -0.05, -1.0]
          reach_radius_m: 1.0
          reach_speed_mps: 0.5
          delay_s: 0.3
          pull_force_n: %s
          ramp_s: 0.2
        """)
    steps = """\
        - close_gripper: {max_force_n: 20}
        - lift:          {height_m: 0.1}
        - handover:      {grasp: "{grasp}", position_m: [0.45, -0.28, 0.84], pull_direction: [0, -1, 0], timeout_s: 3}
        """
    runs = {}
    for force in (60, 30):
        s = scene(write_task, CUP % (0.5, 0.0), extra=partner % force)
        runs[force] = run_task(task(write_task, s, PICK, steps))
    r = runs[60]
    assert r["exit_code"] == 1 and reasons(r) == [("handover", "SLIPPED")], r["failure"]
    assert r["failure"]["node"] == "tree.sequence[5].handover"
    m = r["failure"]["message"]
    assert m.startswith("cup left the fingers before the pull was felt (pull signal ") and m.endswith(" N)"), m
    assert float(m.split("pull signal ")[1].split(" N")[0]) < 5.0
    cup = r["objects"]["cup"]  # below where it was held (its bottom at 0.84 m), not dropped: the hand took it
    assert cup["position_m"][2] < 0.89 - 0.03 and cup["position_m"][2] > 0.7
    assert not r["safety"]["estop"]
    r = runs[30]
    assert r["exit_code"] == 1 and reasons(r) == [("handover", "HANDOVER_TIMEOUT")], r["failure"]
    assert r["failure"]["message"].startswith("nobody pulled within 3.0 s (largest pull ")
    assert r["failure"]["message"].endswith("still holding cup")
    cup = r["objects"]["cup"]  # still held where it was offered: its centre 5 cm above its bottom
    assert abs(cup["position_m"][2] - 0.89) < 0.002
