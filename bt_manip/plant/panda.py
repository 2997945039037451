"""The Franka Panda of pybullet_data: Cartesian motion through IK, a force-limited gripper, and a
wrist force/torque sensor.

Measured traps this module avoids (see the plant notes): the fingers are not coupled by pybullet (a
gear constraint couples them); one IK call from far away is inaccurate (we call plain IK every control
step from the current state and clamp to the joint limits, and check reachability on a separate
kinematic copy of the robot); stepping the orientation in one jump gives force transients (the
orientation is interpolated with the position along one online trapezoidal profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as p
import pybullet_data

from .geometry import quat_angle, quat_to_matrix, slerp

ARM_JOINTS = list(range(7))
HAND_JOINT = 8  # panda_hand_joint (fixed): carries the wrist force/torque sensor
FINGER_JOINTS = (9, 10)
TCP_LINK = 11  # panda_grasptarget, 0.105 m out from the hand frame
HAND_LINK = 8
#: A comfortable "ready" configuration with the gripper pointing down, in front of the base.
Q_HOME = (0.0, -0.30, 0.0, -2.20, 0.0, 1.90, 0.785)
MAX_TORQUE_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
MAX_JOINT_SPEED_RADPS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
FINGER_MAX_M = 0.04  # per finger; 80 mm stroke
#: Robot speed limit at the TCP (m/s), whatever a skill asks.
ROBOT_MAX_TCP_SPEED_MPS = 1.0
#: One radian of re-orientation counts as this much path length, so that at the collaborative
#: 0.25 m/s the hand turns at no more than 1 rad/s.
RAD_AS_M = 0.25
JOINT_MARGIN_RAD = 0.01


@dataclass
class Motion:
    """A straight-line Cartesian move, advanced online so the speed cap may change at any step.

    ``state``: 'running' until the path end is reached and the TCP has settled there ('done'), or
    'failed' (with ``reason``) when the TCP does not get there.
    """

    start_pos: np.ndarray
    start_orn: np.ndarray
    goal_pos: np.ndarray
    goal_orn: np.ndarray
    max_speed_mps: float
    accel_mps2: float = 0.5
    stop_decel_mps2: float = 2.0
    pos_tol_m: float = 0.002
    orn_tol_rad: float = 0.02
    settle_timeout_s: float = 1.0
    s: float = 0.0
    v: float = 0.0
    state: str = "running"
    reason: str | None = None
    settle_time_s: float = 0.0
    final_error_m: float = math.nan
    length: float = field(init=False)
    lin_len: float = field(init=False)

    def __post_init__(self) -> None:
        self.lin_len = float(np.linalg.norm(self.goal_pos - self.start_pos))
        ang = quat_angle(self.start_orn, self.goal_orn)
        self.length = max(self.lin_len, ang * RAD_AS_M, 1e-9)

    @property
    def remaining_m(self) -> float:
        return (self.length - self.s) * (self.lin_len / self.length)

    def advance(self, dt: float, speed_cap_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """Move the path parameter one control step; return the commanded pose."""
        vmax = max(0.0, min(self.max_speed_mps, speed_cap_mps))
        remaining = self.length - self.s
        v_brake = math.sqrt(max(0.0, 2.0 * self.accel_mps2 * remaining))
        target = min(vmax, v_brake)
        if self.v < target:
            self.v = min(target, self.v + self.accel_mps2 * dt)
        else:
            self.v = max(target, self.v - self.stop_decel_mps2 * dt)
        self.s = min(self.length, self.s + self.v * dt)
        if remaining <= 1e-6:
            self.s = self.length
        u = self.s / self.length
        pos = self.start_pos + u * (self.goal_pos - self.start_pos)
        orn = slerp(self.start_orn, self.goal_orn, u)
        return pos, orn

    @property
    def at_end(self) -> bool:
        return self.s >= self.length


class KinematicModel:
    """A copy of the robot in its own physics client, used for IK checks without moving the robot."""

    def __init__(self, urdf: str, base_pos, base_orn):
        self.client = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.body = p.loadURDF(
            urdf, base_pos, base_orn, useFixedBase=True, physicsClientId=self.client
        )
        info = [p.getJointInfo(self.body, j, physicsClientId=self.client) for j in ARM_JOINTS]
        self.lower = np.array([i[8] for i in info]) + JOINT_MARGIN_RAD
        self.upper = np.array([i[9] for i in info]) - JOINT_MARGIN_RAD

    def set_q(self, q) -> None:
        for j, v in zip(ARM_JOINTS, q):
            p.resetJointState(self.body, j, float(v), physicsClientId=self.client)

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        self.set_q(q)
        st = p.getLinkState(self.body, TCP_LINK, computeForwardKinematics=1, physicsClientId=self.client)
        return np.array(st[4]), np.array(st[5])

    def solve(self, pos, orn, seed_q, iterations: int = 60) -> tuple[np.ndarray, float, float]:
        """Iterated IK from ``seed_q``; returns (q, position error m, orientation error rad)."""
        q = np.array(seed_q, dtype=float)
        best = (q, math.inf, math.inf)
        for _ in range(iterations):
            self.set_q(q)
            sol = p.calculateInverseKinematics(
                self.body, TCP_LINK, list(pos), list(orn), maxNumIterations=20,
                residualThreshold=1e-6, physicsClientId=self.client,
            )
            q = np.clip(np.array(sol[:7]), self.lower, self.upper)
            fpos, forn = self.fk(q)
            perr = float(np.linalg.norm(fpos - pos))
            oerr = quat_angle(forn, orn)
            if perr + 0.1 * oerr < best[1] + 0.1 * best[2]:
                best = (q.copy(), perr, oerr)
            if perr < 2e-4 and oerr < 2e-3:
                break
        return best

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)


class Panda:
    """The arm and gripper, controlled at every physics step by :meth:`control`.

    Skills never set joint targets themselves: they start a :class:`Motion` with :meth:`move_to`
    (or :meth:`move_joints`) and poll it; they set the gripper with :meth:`set_gripper`.
    The plant's safety monitor sets :attr:`speed_cap_mps` and may :meth:`halt` the arm.
    """

    URDF = "franka_panda/panda.urdf"

    def __init__(self, client: int, base_pos, base_orn=(0, 0, 0, 1), finger_friction: float = 1.0):
        self.client = client
        self.body = p.loadURDF(
            self.URDF, base_pos, base_orn, useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client,
        )
        c = client
        info = [p.getJointInfo(self.body, j, physicsClientId=c) for j in ARM_JOINTS]
        self.lower = np.array([i[8] for i in info]) + JOINT_MARGIN_RAD
        self.upper = np.array([i[9] for i in info]) - JOINT_MARGIN_RAD
        for j, q in zip(ARM_JOINTS, Q_HOME):
            p.resetJointState(self.body, j, q, physicsClientId=c)
        for j in FINGER_JOINTS:
            p.resetJointState(self.body, j, FINGER_MAX_M, physicsClientId=c)
            p.changeDynamics(self.body, j, lateralFriction=finger_friction, physicsClientId=c)
        # Couple the fingers: pybullet ignores <mimic>.
        gear = p.createConstraint(
            self.body, FINGER_JOINTS[0], self.body, FINGER_JOINTS[1], jointType=p.JOINT_GEAR,
            jointAxis=[1, 0, 0], parentFramePosition=[0, 0, 0], childFramePosition=[0, 0, 0],
            physicsClientId=c,
        )
        p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=c)
        p.enableJointForceTorqueSensor(self.body, HAND_JOINT, True, physicsClientId=c)
        self.kin = KinematicModel(self.URDF, base_pos, base_orn)

        self.q_target = np.array(Q_HOME, dtype=float)
        self.motion: Motion | None = None
        self.joint_motion: dict | None = None
        #: Speed cap (m/s) set by the safety monitor every step; skills cannot raise it.
        self.speed_cap_mps = ROBOT_MAX_TCP_SPEED_MPS
        self.halted = False
        self.gripper_target_m = 2 * FINGER_MAX_M
        self.gripper_force_n = 20.0
        self.cmd_pos, self.cmd_orn = self.tcp_pose()
        self._apply_gripper()
        self._apply_arm(np.zeros(7))

    # -- state -----------------------------------------------------------------------------
    def q(self) -> np.ndarray:
        states = p.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        st = p.getLinkState(self.body, TCP_LINK, computeForwardKinematics=1, physicsClientId=self.client)
        return np.array(st[4]), np.array(st[5])

    def tcp_velocity(self) -> np.ndarray:
        st = p.getLinkState(
            self.body, TCP_LINK, computeLinkVelocity=1, computeForwardKinematics=1,
            physicsClientId=self.client,
        )
        return np.array(st[6])

    def gripper_width(self) -> float:
        s = p.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.client)
        return float(s[0][0] + s[1][0])

    def finger_forces(self) -> tuple[float, float]:
        """Force (N) each finger motor applies, closing positive."""
        s = p.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.client)
        return (-float(s[0][3]), -float(s[1][3]))

    def wrench_raw(self) -> np.ndarray:
        """Wrist force/torque in the world frame (unfiltered, uncompensated): [Fx Fy Fz Mx My Mz]."""
        st = p.getJointState(self.body, HAND_JOINT, physicsClientId=self.client)
        hand = p.getLinkState(self.body, HAND_LINK, computeForwardKinematics=1, physicsClientId=self.client)
        r = quat_to_matrix(hand[5])
        f = r @ np.array(st[2][:3])
        m = r @ np.array(st[2][3:])
        return np.concatenate([f, m])

    @property
    def moving(self) -> bool:
        return (self.motion is not None and self.motion.state == "running") or (
            self.joint_motion is not None and self.joint_motion["state"] == "running"
        )

    # -- commands from skills ----------------------------------------------------------------
    def move_to(self, pos, orn, speed_mps: float, accel_mps2: float = 0.5, pos_tol_m: float = 0.002) -> Motion:
        """Start a straight-line move of the TCP to (pos, orn); returns the Motion to poll."""
        start_pos, start_orn = self.cmd_pos.copy(), self.cmd_orn.copy()
        self.joint_motion = None
        self.motion = Motion(
            start_pos, start_orn, np.asarray(pos, dtype=float), np.asarray(orn, dtype=float),
            max_speed_mps=min(float(speed_mps), ROBOT_MAX_TCP_SPEED_MPS), accel_mps2=accel_mps2,
            pos_tol_m=pos_tol_m,
        )
        return self.motion

    def move_joints(self, q_goal, speed_frac: float = 0.3) -> dict:
        """Start a joint-space move (synchronised, trapezoid-free linear blend) to ``q_goal``."""
        q0 = self.q_target.copy()
        q_goal = np.clip(np.asarray(q_goal, dtype=float), self.lower, self.upper)
        dq = np.abs(q_goal - q0)
        duration = max(float(np.max(dq / (np.array(MAX_JOINT_SPEED_RADPS) * speed_frac))), 0.2)
        self.motion = None
        self.joint_motion = {"q0": q0, "q1": q_goal, "t": 0.0, "T": duration, "state": "running",
                             "settle": 0.0}
        return self.joint_motion

    def cancel(self) -> None:
        """Stop the current move where the command is now (used when a skill is interrupted)."""
        if self.motion is not None and self.motion.state == "running":
            self.motion.state = "cancelled"
        if self.joint_motion is not None and self.joint_motion["state"] == "running":
            self.joint_motion["state"] = "cancelled"
        self.motion = None
        self.joint_motion = None

    def halt(self) -> None:
        """Emergency stop (category 2): cancel motion and hold the measured position."""
        self.cancel()
        self.halted = True
        self.q_target = self.q()
        self.cmd_pos, self.cmd_orn = self.tcp_pose()
        self._apply_arm(np.zeros(7))

    def release_halt(self) -> None:
        self.halted = False

    def set_gripper(self, width_m: float, force_n: float) -> None:
        """Drive both fingers towards ``width_m`` total opening, each pushing at most ``force_n``."""
        self.gripper_target_m = float(np.clip(width_m, 0.0, 2 * FINGER_MAX_M))
        self.gripper_force_n = float(max(0.0, force_n))
        self._apply_gripper()

    # -- per-step control ----------------------------------------------------------------------
    def control(self, dt: float) -> None:
        """Called by the plant before every physics step."""
        if self.halted:
            return
        dq_ff = np.zeros(7)
        if self.motion is not None and self.motion.state == "running":
            m = self.motion
            pos, orn = m.advance(dt, self.speed_cap_mps)
            self.cmd_pos, self.cmd_orn = pos, orn
            q_prev = self.q_target
            self.q_target = self._ik(pos, orn)
            dq_ff = (self.q_target - q_prev) / dt
            if m.at_end:
                m.settle_time_s += dt
                tpos, torn = self.tcp_pose()
                perr = float(np.linalg.norm(tpos - m.goal_pos))
                oerr = quat_angle(torn, m.goal_orn)
                m.final_error_m = perr
                if perr <= m.pos_tol_m and oerr <= m.orn_tol_rad:
                    m.state = "done"
                elif m.settle_time_s > m.settle_timeout_s:
                    m.state = "failed"
                    m.reason = "TRACKING"
        elif self.joint_motion is not None and self.joint_motion["state"] == "running":
            jm = self.joint_motion
            jm["t"] = min(jm["T"], jm["t"] + dt)
            u = jm["t"] / jm["T"]
            u = u * u * (3 - 2 * u)  # smoothstep: zero speed at both ends
            q_prev = self.q_target
            self.q_target = jm["q0"] + u * (jm["q1"] - jm["q0"])
            dq_ff = (self.q_target - q_prev) / dt
            if jm["t"] >= jm["T"]:
                jm["settle"] += dt
                err = float(np.max(np.abs(self.q() - jm["q1"])))
                if err < 0.01:
                    jm["state"] = "done"
                    self.cmd_pos, self.cmd_orn = self.tcp_pose()
                elif jm["settle"] > 1.0:
                    jm["state"] = "failed"
                    self.cmd_pos, self.cmd_orn = self.tcp_pose()
        self._apply_arm(dq_ff)

    def _ik(self, pos, orn) -> np.ndarray:
        sol = p.calculateInverseKinematics(
            self.body, TCP_LINK, list(pos), list(orn), maxNumIterations=5,
            residualThreshold=1e-5, physicsClientId=self.client,
        )
        return np.clip(np.array(sol[:7]), self.lower, self.upper)

    def _apply_arm(self, dq_ff: np.ndarray) -> None:
        p.setJointMotorControlArray(
            self.body, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=list(self.q_target),
            targetVelocities=list(dq_ff), forces=list(MAX_TORQUE_NM),
            positionGains=[0.2] * 7, velocityGains=[1.0] * 7, physicsClientId=self.client,
        )

    def _apply_gripper(self) -> None:
        half = self.gripper_target_m / 2
        for j in FINGER_JOINTS:
            p.setJointMotorControl2(
                self.body, j, p.POSITION_CONTROL, targetPosition=half, force=self.gripper_force_n,
                maxVelocity=0.1, physicsClientId=self.client,
            )

    # -- planning helpers ------------------------------------------------------------------
    def reachable(self, pos, orn, tol_m: float = 0.003, tol_rad: float = 0.03) -> tuple[bool, float]:
        """Can the TCP reach (pos, orn) within the joint limits? Checked on the kinematic copy."""
        _, perr, oerr = self.kin.solve(np.asarray(pos), np.asarray(orn), self.q())
        return (perr <= tol_m and oerr <= tol_rad), perr

    def close(self) -> None:
        self.kin.close()
