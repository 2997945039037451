"""IK_UNREACHABLE messages give the position and the orientation error of the IK solve, and say
which of the two is over its tolerance (on the real plant: the arm's kinematic copy)."""

from __future__ import annotations

import math
import re

import numpy as np
import pybullet as p

import bt_manip
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task
from bt_manip.skills.motion import ik_miss, reach_tolerances, unreachable_why

from .conftest import SIM
from .test_skill_motion import PutGrasp

_IK = re.compile(
    r"IK position error (?P<p1>[\d.]+) mm, over the tolerance (?P<tp1>[\d.]+) mm; orientation (?P<o1>[\d.]+) deg"
    r"|IK orientation error (?P<o2>[\d.]+) deg, over the tolerance (?P<to2>[\d.]+) deg; position (?P<p2>[\d.]+) mm"
    r"|IK error (?P<p3>[\d.]+) mm and (?P<o3>[\d.]+) deg, over the tolerances (?P<tp3>[\d.]+) mm and "
    r"(?P<to3>[\d.]+) deg")


def ik_errors(message: str, tol_mm: float = 2.0, tol_deg: float = 1.1) -> tuple[str, float, float]:
    """(which, position error mm, orientation error deg) from an IK_UNREACHABLE message, checking
    that ``which`` ('position', 'orientation' or 'both') names exactly the errors over tolerance."""
    m = _IK.search(message)
    assert m, message
    g = {k: float(v) for k, v in m.groupdict().items() if v is not None}
    if "p1" in g:
        which, mm, deg, tols = "position", g["p1"], g["o1"], {"tp1": tol_mm}
    elif "o2" in g:
        which, mm, deg, tols = "orientation", g["p2"], g["o2"], {"to2": tol_deg}
    else:
        which, mm, deg, tols = "both", g["p3"], g["o3"], {"tp3": tol_mm, "to3": tol_deg}
    for k, v in tols.items():
        assert g[k] == v, (message, k, v)
    assert (mm > tol_mm) == (which in ("position", "both")), message
    assert (deg > tol_deg) == (which in ("orientation", "both")), message
    return which, mm, deg


def test_ik_miss_names_the_error_over_its_tolerance():
    assert ik_miss(0.012, 0.005, 0.003, 0.03) == (
        "IK position error 12.0 mm, over the tolerance 3 mm; orientation 0.3 deg")
    assert ik_miss(0.0004, 0.0925, 0.003, 0.03) == (
        "IK orientation error 5.3 deg, over the tolerance 1.7 deg; position 0.4 mm")
    assert ik_miss(0.012, 1.107, 0.003, 0.03) == (
        "IK error 12.0 mm and 63.4 deg, over the tolerances 3 mm and 1.7 deg")


def test_unreachable_why_on_the_arm():
    plant = Plant(load_scene(SIM / "table_cup.yaml"), seed=0)
    try:
        arm = plant.arm
        # What counts as reachable is what a move settles to: a pose reachable only to 3 mm (the
        # tolerance before) was planned, and its move could never finish.
        from bt_manip.grasping.reach import make_reach
        from bt_manip.plant.panda import Motion

        fields = Motion.__dataclass_fields__
        assert reach_tolerances() == (fields["pos_tol_m"].default, fields["orn_tol_rad"].default) == (0.002, 0.02)
        import inspect

        sig = inspect.signature(make_reach).parameters
        assert (sig["tol_m"].default, sig["tol_rad"].default) == reach_tolerances()
        _, home_orn = arm.tcp_pose()
        # The hand turned 3 rad about its own axis at (0.6, 0, 0.7): the position is reached, the
        # wrist cannot turn that far there.
        _, turned = p.multiplyTransforms([0, 0, 0], home_orn, [0, 0, 0], p.getQuaternionFromEuler([0, 0, 3.0]))
        ok, perr = arm.reachable([0.6, 0.0, 0.7], turned)
        assert not ok and perr < 0.003
        which, mm, deg = ik_errors(unreachable_why(arm, [0.6, 0.0, 0.7], turned))
        assert which == "orientation" and deg > 3 and abs(mm - perr * 1000) < 0.05
        # Out of the arm's reach in position (1.2 m out), the hand pointing down as at home.
        ok, perr = arm.reachable([1.2, 0.0, 0.8], home_orn)
        assert not ok
        which, mm, deg = ik_errors(unreachable_why(arm, [1.2, 0.0, 0.8], home_orn))
        assert which in ("position", "both") and mm > 300 and abs(mm - perr * 1000) < 0.05
    finally:
        plant.close()


def test_handover_turned_past_the_wrist_reports_the_orientation(write_task):
    # The first handover turns the hand to a pull along -y (and times out: nobody pulls); the second
    # asks for a pull along +y from there, half a turn more: the solve misses the orientation by
    # tens of degrees. The message used to give only "(IK error 12 mm)".
    t = write_task(f"""\
        task: turned
        scene: {SIM}/table_cup.yaml
        tree:
          sequence:
            - detect_object: {{target: cup, output: "{{cup}}"}}
            - plan_grasp:    {{object: "{{cup}}", output: "{{grasps}}"}}
            - approach:      {{grasp: "{{grasps}}", chosen: "{{grasp}}", standoff_m: 0.10}}
            - close_gripper: {{max_force_n: 20}}
            - lift:          {{height_m: 0.10}}
            - selector:
                on_failure: [HANDOVER_TIMEOUT]
                children:
                  - handover: {{grasp: "{{grasp}}", position_m: [0.45, -0.28, 0.84], pull_direction: [0, -1, 0], timeout_s: 0.1}}
                  - handover: {{grasp: "{{grasp}}", position_m: [0.45, -0.28, 0.84], pull_direction: [0, 1, 0], timeout_s: 0.1}}
        """)
    r = run_task(bt_manip.load_task(t), seed=0)
    f = r["failure"]
    assert r["exit_code"] == 1 and f["reason"] == "IK_UNREACHABLE" and f["kind"] == "handover", f
    assert f["message"].startswith("above the handover pose [0.45, -0.28, ") and "is out of reach (" in f["message"]
    which, mm, deg = ik_errors(f["message"])
    assert which in ("orientation", "both") and deg > 20, f["message"]
    assert math.isfinite(mm) and np.isfinite(deg)


def test_approach_to_a_grasp_the_wrist_cannot_turn_to(write_task):
    # A top grasp at (0.6, 0, 0.7) with the hand turned 3 rad about its axis: the pre-grasp's position
    # is reached, its orientation is not; approach says so (it used to give only "IK error 1 mm").
    from bt_manip.types import Grasp

    _, down_turned = p.multiplyTransforms([0, 0, 0], [1, 0, 0, 0], [0, 0, 0], p.getQuaternionFromEuler([0, 0, 3.0]))
    g = Grasp((0.6, 0.0, 0.7), tuple(down_turned), 0.07, (0, 0, -1.0), 1.0, "top", "cup")
    t = write_task(f"""\
        task: turned_grasp
        scene: {SIM}/table_cup.yaml
        blackboard: {{g: null}}
        tree:
          approach: {{grasp: "{{g}}", standoff_m: 0.10}}
        """)
    r = run_task(bt_manip.load_task(t), observers=[PutGrasp(g)])
    f = r["failure"]
    assert r["exit_code"] == 1 and f["reason"] == "IK_UNREACHABLE", f
    assert f["message"].startswith("none of 1 grasps is reachable (#0 top q=1.00 pre-grasp: IK "), f["message"]
    which, mm, deg = ik_errors(f["message"])
    assert which == "orientation" and deg > 3 and mm < 3, f["message"]
