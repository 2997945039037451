"""Motion skills on the real plant: approach, close_gripper, lift, transport, place, open_gripper,
retreat, move_home; each one's success and its failure reasons, measured."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import py_trees
import pytest

import bt_manip
from bt_manip.plant.geometry import top_down_quat
from bt_manip.runner import run_task
from bt_manip.types import Grasp

from .conftest import SIM, TASKS

PICK = """\
- detect_object: {target: cup, output: "{cup}"}
- plan_grasp:    {object: "{cup}", output: "{grasps}"}
- approach:      {grasp: "{grasps}", chosen: "{grasp}"}
- close_gripper: {max_force_n: 20}
- lift:          {height_m: 0.08}
"""


def cup_scene(write_task, mass=0.2, friction=1.0, pos=(0.5, 0.05)):
    return write_task(f"""\
        scene: one_cup
        objects:
          - {{name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: {mass},
             friction: {friction}, position_m: [{pos[0]}, {pos[1]}]}}
        """, "scene.yaml")


def task(write_task, scene, *steps: str, extra: str = "", success: str = ""):
    body = textwrap.indent("".join(textwrap.dedent(s) for s in steps), "    ")
    return bt_manip.load_task(write_task(f"task: t\nscene: {scene}\n{extra}tree:\n  sequence:\n{body}{success}"))


def tilt(report, name) -> float:
    x, y, _, _ = report["objects"][name]["orientation_xyzw"]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))


def test_pick_and_place_cup_gently_and_precisely():
    r = run_task(bt_manip.load_task(TASKS / "pick_and_place_cup.yaml"), seed=0)
    assert r["exit_code"] == 0, r["failure"]
    c = r["criteria"][0]["value"]
    assert c["error_m"] < 0.005 and not c["held"] and tilt(r, "cup") < 2
    # Set down through the wrist sensor with a soft grip: far below the 40 N limit.
    assert r["safety"]["peak_force_n"] < 15 and not r["safety"]["estop"]
    assert r["safety"]["max_tcp_speed_mps"] < 0.27
    assert r["failures"] == []


class PutGrasp:
    """Observer that writes a hand-made grasp to the blackboard before the first tick."""

    def __init__(self, grasp: Grasp):
        self.grasp = grasp

    def on_start(self, run):
        py_trees.blackboard.Blackboard.set(f"{run.ctx.namespace}/g", self.grasp)

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        pass


def test_close_gripper_off_centre_squeezes_out_slipped(write_task):
    # A chord 28 mm off the axis of a slippery cup: the contacts are far outside the friction cones.
    scene = cup_scene(write_task, friction=0.3, pos=(0.5, 0.0))
    t = task(write_task, scene, """\
        - approach: {grasp: "{g}", standoff_m: 0.08}
        - close_gripper: {max_force_n: 20}
        """, extra="blackboard: {g: null}\n")
    g = Grasp((0.5, 0.028, 0.695), tuple(top_down_quat(0.0)), 0.07, (0, 0, -1.0), 1.0, "top", "cup")
    r = run_task(t, observers=[PutGrasp(g)])
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "SLIPPED"
    assert r["failure"]["node"] == "tree.sequence[1].close_gripper"
    assert "squeezed out" in r["failure"]["message"]
    # The cup was pushed aside, not grasped.
    moved = np.subtract(r["objects"]["cup"]["position_m"][:2], r["objects"]["cup"]["initial_position_m"][:2])
    assert np.linalg.norm(moved) > 0.01


def test_gripper_timeouts(write_task):
    scene = cup_scene(write_task)
    r = run_task(task(write_task, scene, "- open_gripper: {width_m: 0.02, timeout_s: 0.05}\n"))
    assert r["failure"]["reason"] == "TIMEOUT" and "opening stuck" in r["failure"]["message"]
    r = run_task(task(write_task, scene, "- close_gripper: {max_force_n: 10, timeout_s: 0.05}\n"))
    assert r["failure"]["reason"] == "TIMEOUT" and "still closing" in r["failure"]["message"]


def test_heavy_slippery_cup_slips_on_lift(write_task):
    scene = cup_scene(write_task, mass=3.0, friction=0.15)
    r = run_task(task(write_task, scene, PICK.replace("max_force_n: 20", "max_force_n: 10")))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "SLIPPED"
    assert r["failure"]["kind"] == "lift"
    cup = r["objects"]["cup"]
    assert cup["position_m"][2] - cup["initial_position_m"][2] < 0.01  # it stayed on the table


def test_transport_out_of_reach_and_place_without_contact(write_task):
    scene = cup_scene(write_task)
    r = run_task(task(write_task, scene, PICK, "- transport: {grasp: \"{grasp}\", position_m: [1.05, 0.0]}\n"))
    assert r["failure"]["reason"] == "IK_UNREACHABLE" and r["failure"]["kind"] == "transport"
    # Told the surface is 2 cm higher than it is: it lowers to the target height, feels nothing,
    # and releases there; the cup drops the last 12 mm and stands.
    r = run_task(task(write_task, scene, PICK, """\
        - transport: {grasp: "{grasp}", position_m: [0.5, -0.15]}
        - place: {grasp: "{grasp}", surface_z_m: 0.645}
        - retreat: {distance_m: 0.05}
        """))
    assert r["exit_code"] == 0, r["failure"]
    assert tilt(r, "cup") < 5
    assert abs(r["objects"]["cup"]["position_m"][2] - 0.675) < 0.002


def test_place_and_retreat_refuse(write_task):
    scene = cup_scene(write_task)
    r = run_task(task(write_task, scene, """\
        - detect_object: {target: cup, output: "{cup}"}
        - plan_grasp:    {object: "{cup}", output: "{grasps}"}
        - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
        - place:         {grasp: "{grasp}"}
        """))
    assert r["failure"]["reason"] == "SLIPPED" and "nothing is held" in r["failure"]["message"]
    r = run_task(task(write_task, scene, "- retreat: {distance_m: 0.5}\n"))
    assert r["failure"]["reason"] == "IK_UNREACHABLE" and r["failure"]["kind"] == "retreat"


class _StartOverTheTray:
    """Before the first tick, move the joints to where clear_table (seed 3) left the arm after a
    place in the tray: TCP 0.30 m above the table over the tray's far corner, in a drifted
    configuration; then record the TCP height at every physics step."""

    Q = [0.8109, 0.7064, -1.6837, -2.1046, 0.7502, 1.9008, -1.2012]

    def __init__(self):
        self.z: list[float] = []
        self.z0 = None

    def on_start(self, run):
        plant, arm = run.plant, run.plant.arm
        with plant.safety.motion_scope("test set-up"):  # the arm takes commands only in a scope
            move = arm.move_joints(self.Q, speed_frac=0.5)
            for _ in range(3000):
                plant.step()
                if move["state"] != "running":
                    break
        assert move["state"] == "done"
        self.z0 = float(arm.tcp_pose()[0][2])
        plant.step_hooks.append(lambda *a: self.z.append(float(arm.tcp_pose()[0][2])))

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        pass


def test_move_home_does_not_swing_down_from_over_the_tray(write_task):
    from bt_manip.plant.panda import Q_HOME
    from bt_manip.plant.plant import Plant
    from bt_manip.plant.scene import load_scene

    # The premise, on the arm's kinematic copy: the plain joint move home from there dips the TCP
    # about 9 cm (in clear_table, into a bottle standing in the tray).
    with Plant(load_scene(SIM / "table_clear.yaml"), seed=3) as plant:
        kin = plant.arm.kin
        q0, q1 = np.array(_StartOverTheTray.Q), np.array(Q_HOME)
        zs = [kin.fk(q0 + (u * u * (3 - 2 * u)) * (q1 - q0))[0][2] for u in np.linspace(0, 1, 25)]
    assert min(zs) < zs[0] - 0.05

    t = write_task("""\
        task: home
        scene: {SIM}/table_clear.yaml
        tree: {move_home: {}}
        """)
    probe = _StartOverTheTray()
    r = run_task(bt_manip.load_task(t), seed=3, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    assert abs(probe.z0 - 0.925) < 0.01
    # move_home rises higher first, so that the joint move keeps the TCP above the 0.30 m safe
    # height (within its 2 cm allowance), and ends at home.
    assert min(probe.z) > probe.z0 - 0.025
    with Plant(load_scene(SIM / "table_clear.yaml"), seed=3) as plant:
        home_z = plant.arm.kin.fk(np.array(Q_HOME))[0][2]
    assert abs(probe.z[-1] - home_z) < 0.01


class _HighestCup:
    """Observer: the highest the cup's bottom got during the run (m)."""

    def __init__(self):
        self.z = -math.inf

    def on_start(self, run) -> None:
        pass

    def on_tick(self, run) -> None:
        self.z = max(self.z, float(run.plant.true_pose("cup")[0][2]) - 0.05)

    def on_end(self, run, report) -> None:
        pass


@pytest.mark.parametrize("bottle", [True, False])
def test_transport_carries_over_what_the_camera_saw_in_the_way(write_task, bottle):
    """A 22 cm bottle stands between the cup and where it goes: transport raises its carry height
    so the cup passes 3 cm over the bottle's top as the camera saw it (the default 10 cm carry
    height hit it: a collision e-stop, or, carried higher, a toppled bottle); with no bottle it
    carries at the default height."""
    objects = ["{name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, "
               "position_m: [0.5, 0.15]}"]
    if bottle:
        objects.append("{name: bottle, category: bottle, shape: cylinder, radius_m: 0.03, height_m: 0.22, "
                       "mass_kg: 0.4, position_m: [0.5, 0.0]}")
    scene = write_task("scene: s\nobjects:\n" + "".join(f"  - {o}\n" for o in objects), "scene.yaml")
    spec = task(write_task, scene, PICK, """\
        - transport: {grasp: "{grasp}", position_m: [0.5, -0.15]}
        - place: {grasp: "{grasp}"}
        """)
    seen = _HighestCup()
    r = run_task(spec, observers=[seen])
    assert r["exit_code"] == 0 and not r["safety"]["estop"], r["failure"]
    cup = r["objects"]["cup"]["position_m"]
    assert abs(cup[0] - 0.5) < 0.005 and abs(cup[1] + 0.15) < 0.005 and tilt(r, "cup") < 2
    top = 0.625 + 0.22
    if bottle:
        b = r["objects"]["bottle"]
        assert math.dist(b["position_m"][:2], (0.5, 0.0)) < 0.002 and tilt(r, "bottle") < 1, b
        assert top + 0.025 < seen.z < top + 0.04, seen.z  # 3 cm over the top the camera saw
    else:
        assert abs(seen.z - (0.625 + 0.10)) < 0.01, seen.z  # the default carry height
