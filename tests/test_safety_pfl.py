"""Power and force limiting: the arm's effective mass from the mass matrix, checked against the
plant's own dynamics, and the ISO/TS 15066 speed relation."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pybullet as p
import pytest

import bt_manip
from bt_manip.runner import run_task

from bt_manip.plant.panda import TCP_LINK
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.safety.pfl import BODY_REGIONS, effective_mass_kg, pfl_speed_mps

from .conftest import ROOT, SIM


def _movable(body, c):
    return [j for j in range(p.getNumJoints(body, physicsClientId=c))
            if p.getJointInfo(body, j, physicsClientId=c)[2] != p.JOINT_FIXED]


def test_effective_mass_matches_the_response_to_a_force_at_the_tcp():
    with Plant(load_scene(SIM / "table_cup.yaml"), seed=0) as plant:
        c, body = plant.client, plant.arm.body
        joints = _movable(body, c)
        q = [p.getJointState(body, j, physicsClientId=c)[0] for j in joints]
        u = np.array([0.0, 0.0, -1.0])
        m = effective_mass_kg(body, TCP_LINK, q, u, c)
        assert 0.5 < m < 50.0
        # Free the joints (no motors, no gravity) and push the TCP with 10 N along u for one step:
        # the TCP's acceleration along u is F / m.
        p.setGravity(0, 0, 0, physicsClientId=c)
        for j in joints:
            p.resetJointState(body, j, p.getJointState(body, j, physicsClientId=c)[0], 0.0, physicsClientId=c)
            p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=c)
        for cid in range(p.getNumConstraints(physicsClientId=c)):
            p.removeConstraint(p.getConstraintUniqueId(cid, physicsClientId=c), physicsClientId=c)
        pos = p.getLinkState(body, TCP_LINK, computeForwardKinematics=1, physicsClientId=c)[4]
        p.applyExternalForce(body, TCP_LINK, (10.0 * u).tolist(), pos, p.WORLD_FRAME, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        v = np.array(p.getLinkState(body, TCP_LINK, computeLinkVelocity=1, physicsClientId=c)[6])
        a = float(v @ u) / plant.dt
        assert math.isclose(10.0 / a, m, rel_tol=0.15), (10.0 / a, m)


def test_pfl_speed_relation_for_the_hand_region():
    hand = BODY_REGIONS["hand"]
    v = pfl_speed_mps(hand.transient_force_n, hand.stiffness_npm, 5.0, hand.mass_kg)
    m_eff = 1.0 / (1.0 / 5.0 + 1.0 / 0.6)
    assert math.isclose(v, 140.0 / math.sqrt(75_000.0 * m_eff))
    assert 0.6 < v < 0.8  # ISO/TS 15066 A.3's order for a 5 kg robot on the hand: ~0.7 m/s
    # A fixed surface (infinite mass) allows less than a body that gives way.
    assert pfl_speed_mps(140.0, 75_000.0, 5.0) < v


# -- the cap on the real plant ---------------------------------------------------------------

PLUGIN = ROOT / "tests" / "pfl_plugin.py"
MAX_FORCE_N = 40.0


class _Probe:
    """Per physics step: filtered and raw wrist force, TCP speed, and the monitor's contact cap."""

    def __init__(self):
        self.rows: list[tuple] = []

    def on_start(self, run):
        run.plant.step_hooks.append(self._step)

    def _step(self, plant):
        m, w, arm = plant.safety, plant.wrist, plant.arm
        near = (m.contact_expected and arm.motion is not None and arm.motion.state == "running"
                and arm.motion.remaining_m <= 0.03 and not m.compliant)  # (a yield moves away, at its own limit)
        self.rows.append((m.force_n, float(np.linalg.norm(w.raw[:3] - w.tare[:3])), m.tcp_speed_mps,
                          m.pfl_cap_mps, near))

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        pass

    def peak(self, i: int) -> float:
        return max(r[i] for r in self.rows)


def _pick(write_task, scene: str, target: str, offset_m=(0.0, 0.0, 0.0), extra_scene: str = "") -> str:
    return write_task(f"""\
        task: pfl_pick
        scene: {scene}
        plugins: [{PLUGIN}]
        safety: {{max_force_n: {MAX_FORCE_N}}}
        tree:
          sequence:
            - detect_object:  {{target: {target}, output: "{{obj}}"}}
            - shift_estimate: {{object: "{{obj}}", output: "{{obj}}", offset_m: {list(offset_m)}}}
            - plan_grasp:     {{object: "{{obj}}", output: "{{grasps}}"}}
            - approach:       {{grasp: "{{grasps}}", standoff_m: 0.10}}
            - close_gripper:  {{max_force_n: 20}}
            - lift:           {{height_m: 0.10}}
        success:
          - object_lifted: {{object: {target}, min_height_m: 0.08}}
        """)


def _within_force_limit(r: dict, probe: _Probe) -> None:
    s = r["safety"]
    assert r["exit_code"] != 3, r.get("failure")
    assert not [e for e in s["events"] if e["kind"] == "estop"], s["events"]
    # Measured at every physics step: the filtered force the limits act on, and the raw reading,
    # over 1.5 x max_force_n for no more than 2 steps in a row (a contact spike, shorter than the
    # filter's window) and never near the 150 N transient ceiling.
    assert probe.peak(0) <= 1.5 * MAX_FORCE_N
    assert probe.peak(1) <= 100.0
    run = longest = 0
    for row in probe.rows:
        run = run + 1 if row[1] > 1.5 * MAX_FORCE_N else 0
        longest = max(longest, run)
    assert longest <= 2


@pytest.mark.parametrize("offset_m", [(0.0, 0.015, 0.0), (0.0, 0.0, -0.02)])
def test_misestimated_cup_is_touched_within_the_force_limit(write_task, offset_m):
    """The camera's estimate moved 1.5 cm sideways (a finger lands on the rim) or 2 cm down (the
    fingers reach the table): the touch stays within the force limit, no e-stop; the pick fails
    with a reason or succeeds."""
    probe = _Probe()
    r = run_task(bt_manip.load_task(_pick(write_task, f"{SIM}/table_cup.yaml", "cup", offset_m)),
                 seed=0, observers=[probe])
    _within_force_limit(r, probe)
    assert probe.peak(0) > 20.0  # it did touch (the case is not vacuous)
    # Near the end of the line in (but while it yielded), the TCP kept to the contact cap; a move
    # resuming after a yield overshoots it by up to 15 % (the path and the offset's return).
    near = [(v, cap) for _, _, v, cap, n in probe.rows if n]
    assert near and all(v <= 1.2 * cap for v, cap in near)
    assert max(cap for _, cap in near) < 0.05  # the approach's 0.05 m/s line in was capped


def test_unknown_mug_is_approached_within_the_force_limit(write_task, tmp_path):
    """pybullet_data's mug as a plain ``object`` (no shape model): seed 3."""
    scene = tmp_path / "mug.yaml"
    scene.write_text(textwrap.dedent("""\
        scene: unknown_mug
        objects:
          - name: mug
            category: object
            shape: urdf
            urdf: objects/mug.urdf
            footprint_m: 0.09
            mass_kg: 0.2
            yaw_rad: [-3.14159, 3.14159]
            region: {x_m: [0.45, 0.6], y_m: [-0.15, 0.15]}
        """))
    probe = _Probe()
    r = run_task(bt_manip.load_task(_pick(write_task, scene, "mug", (0.0, 0.0, -0.015))), seed=3, observers=[probe])
    _within_force_limit(r, probe)


def test_push_onto_a_misestimated_box_stays_within_the_force_limit(write_task):
    """The box's estimate moved 2 cm toward the push's start: the fingertips come down on the box."""
    probe = _Probe()
    t = write_task(f"""\
        task: pfl_push
        scene: {SIM}/table_boxes.yaml
        plugins: [{PLUGIN}]
        safety: {{max_force_n: {MAX_FORCE_N}}}
        tree:
          sequence:
            - detect_object:  {{target: base, output: "{{b}}"}}
            - shift_estimate: {{object: "{{b}}", output: "{{b}}", offset_m: [0.02, 0.0, 0.0]}}
            - push: {{object: "{{b}}", direction: [-1, 0], distance_m: 0.06}}
        """)
    r = run_task(bt_manip.load_task(t), seed=0, observers=[probe])
    _within_force_limit(r, probe)


def test_raw_force_over_the_estop_level_for_two_steps_stops_before_the_filter_sees_it():
    """Closed fingers driven onto the cup's rim at 0.15 m/s with no contact phase declared (no
    cap): the raw reading is over the 75 N e-stop level from the contact's second step, while the
    running median still reads ~0; the stop latches then, on the raw signal."""
    from bt_manip.safety.limits import SafetySpec
    from bt_manip.safety.monitor import SafetyMonitor

    with Plant(load_scene(SIM / "table_cup.yaml"), seed=0) as plant:
        arm, c = plant.arm, plant.client
        mon = SafetyMonitor(SafetySpec()).attach(plant)
        with mon.motion_scope("test set-up"):
            mon.set_grasp_targets(["cup"])
            cup = np.array(p.getBasePositionAndOrientation(plant.objects["cup"].body, physicsClientId=c)[0])
            _, orn = arm.tcp_pose()
            arm.set_gripper(0.0, 20.0)
            above = cup + np.array([-0.035, 0.0, 0.0])
            above[2] = plant.table_top_z + 0.14
            m = arm.move_to(above, orn, 0.2)
            for _ in range(1500):
                plant.step()
                if m.at_end and np.linalg.norm(arm.tcp_velocity()) < 1e-3:
                    break
            plant.settle(0.3)
            plant.wrist.set_tare()
            down = above - np.array([0.0, 0.0, 0.06])
            arm.move_to(down, orn, 0.15, accel_mps2=2.0)
            filtered_at_stop = None
            for _ in range(240):
                plant.step()
                if mon.estop is not None:
                    filtered_at_stop = mon.force_n
                    break
    ev = mon.estop
    assert ev is not None and ev.cause == "force" and "raw" in ev.detail, ev
    assert ev.value > SafetySpec().estop_force_n
    assert filtered_at_stop < SafetySpec().estop_force_n  # the filter had not crossed yet
