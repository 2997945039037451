"""The Franka Panda of pybullet_data: Cartesian motion through IK, a force-limited gripper, and a
wrist force/torque sensor.

Measured traps this module avoids (see the plant notes): the fingers are not coupled by pybullet (a
gear constraint couples them); one IK call from far away is inaccurate (we call plain IK every control
step from the current state and clamp to the joint limits, and check reachability on a separate
kinematic copy of the robot); stepping the orientation in one jump gives force transients (the
orientation is interpolated with the position along one online trapezoidal profile); pure position
control is stiff at contact (an impedance law, :class:`Impedance`, makes the arm yield to an
external force once the safety monitor engages it).

Every move is advanced online, one physics step at a time, under :attr:`Panda.speed_cap_mps`, which
the safety monitor may change at any step: a lower cap decelerates the move (2 m/s^2), a zero cap
pauses it, a higher cap resumes it. Joint-space moves are time-scaled so that their TCP speed obeys
the same cap.
"""

from __future__ import annotations

import atexit
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field

import numpy as np
import pybullet as p
import pybullet_data

from .geometry import SlerpPath, quat_angle, quat_to_matrix

ARM_JOINTS = list(range(7))
HAND_JOINT = 8  # panda_hand_joint (fixed): carries the wrist force/torque sensor
FINGER_JOINTS = (9, 10)
TCP_LINK = 11  # panda_grasptarget, 0.105 m out from the hand frame
#: Links whose origins bound how fast the arm sweeps: elbow (3, 4), wrist (5, 6), hand, TCP.
SWEEP_LINKS = [3, 4, 5, 6, 8, 11]
HAND_LINK = 8
#: A comfortable "ready" configuration with the gripper pointing down, in front of the base.
Q_HOME = (0.0, -0.30, 0.0, -2.20, 0.0, 1.90, 0.785)
_Q_HOME_ARRAY = np.array(Q_HOME)
MAX_TORQUE_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
MAX_JOINT_SPEED_RADPS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
FINGER_MAX_M = 0.04  # per finger; 80 mm stroke
#: Robot speed limit at the TCP (m/s), whatever a skill asks.
ROBOT_MAX_TCP_SPEED_MPS = 1.0
#: One radian of re-orientation counts as this much path length, so that at the collaborative
#: 0.25 m/s the hand turns at no more than 1 rad/s.
RAD_AS_M = 0.25
JOINT_MARGIN_RAD = 0.01
#: Fraction of the way to the home posture, in the null space, per step of a moving path.
POSTURE_GAIN = 0.005
#: Deceleration of a move when the speed cap drops (m/s^2 at the TCP). Measured stopping on the
#: plant (``bench/bench_safety.py``): from 0.25 m/s in 0.12 s over 14 mm, from 0.5 m/s in 0.25 s.
STOP_DECEL_MPS2 = 2.0
#: A cap below this (m/s) counts as "stopped": settling timers of moves do not run.
STANDSTILL_MPS = 0.005
#: Speed limit (m/s) of yielding to a push (ISO 10218's collaborative speed); motion back toward
#: the push obeys the arm's speed cap instead.
YIELD_SPEED_LIMIT_MPS = 0.25
#: The yield is commanded at this speed (m/s), under the limit: the TCP overshoots a commanded
#: offset speed by up to 15 % when the contact lets go (measured in the push scene).
YIELD_SPEED_MPS = 0.2
#: Largest offset (m) the impedance law may take from the commanded pose.
MAX_YIELD_M = 0.30
STIFFNESS_RANGE_NPM = (10.0, 2000.0)
#: No link may move faster than this multiple of the move's path speed (nominal moves of the
#: tasks measured at <= 1.5x), nor than the speed cap; at least SWEEP_FLOOR_MPS is always allowed.
SWEEP_FACTOR = 1.5
SWEEP_FLOOR_MPS = 0.05


class CommandRefused(RuntimeError):
    """A motor command that did not come through the safety layer (see :attr:`Panda.command_gate`)."""


def _max_row_norm(d: np.ndarray) -> float:
    """``float(np.max(np.linalg.norm(d, axis=1)))``, bit for bit, without its overhead (it runs at
    every physics step): numpy's row norm is ``sqrt(add.reduce(d * d, axis=1))``, and the square
    root, being monotonic and exactly rounded, commutes with the maximum."""
    return math.sqrt(float(np.add.reduce(d * d, axis=1).max()))


try:  # the gufunc under np.linalg.solve for a vector right-hand side (numpy >= 2: numpy.linalg._umath_linalg)
    from numpy.linalg import _umath_linalg as _LINALG

    _SOLVE1 = _LINALG.solve1
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    _SOLVE1 = None
_CLIP = getattr(getattr(np, "_core", None), "umath", None)
_CLIP = getattr(_CLIP, "clip", None) or np.clip  # the ufunc ndarray.clip calls, without its wrapper


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for a float64 square ``a`` and vector ``b``: the same LAPACK call
    (gesv through numpy's gufunc), so the same values bit for bit, without the wrapper's checks
    (a quarter of the cost; this runs at every physics step). A singular ``a`` raises
    ``np.linalg.LinAlgError``, as ``np.linalg.solve`` does."""
    if _SOLVE1 is None:
        return np.linalg.solve(a, b)
    with np.errstate(invalid="raise", over="ignore", divide="ignore", under="ignore"):
        try:
            return _SOLVE1(a, b, signature="dd->d")
        except FloatingPointError:
            raise np.linalg.LinAlgError("Singular matrix") from None


# Constant arguments of the per-step motor command (built once, not at every physics step).
_FORCES = list(MAX_TORQUE_NM)
_POSITION_GAINS = [0.2] * 7
_VELOCITY_GAINS = [1.0] * 7


@dataclass(frozen=True)
class ImpedanceParams:
    """A translational mass-spring-damper per world axis: M x'' + D x' + K x = F_ext."""

    mass_kg: float
    stiffness_npm: tuple[float, float, float]
    damping_ratio: float = 1.0

    def clamped(self) -> "ImpedanceParams":
        lo, hi = STIFFNESS_RANGE_NPM
        k = tuple(float(min(hi, max(lo, v))) for v in self.stiffness_npm)
        return ImpedanceParams(max(0.5, self.mass_kg), k, max(0.3, self.damping_ratio))


#: Presets: 'compliant' yields 10 cm per 10 N; 'stiff' 5 mm per 10 N. Both critically damped.
IMPEDANCE_PRESETS = {
    "compliant": ImpedanceParams(2.0, (100.0, 100.0, 100.0), 1.0),
    "stiff": ImpedanceParams(2.0, (2000.0, 2000.0, 2000.0), 1.0),
}


class Impedance:
    """Admittance form of an impedance law on the position-controlled arm.

    The offset ``x`` of the commanded TCP position from the move's reference follows
    ``M x'' + D x' + K x = F`` per world axis, with ``F`` the external force on the hand while
    :attr:`active`, and zero otherwise (the spring then returns the arm to the reference). The
    offset's speed is capped: yielding along the force at :data:`YIELD_SPEED_MPS`, moving back toward
    the reference at no more than the arm's speed cap (so a person who pushed is not pushed back
    faster than the separation law allows). Stiffness is clamped to 10..2000 N/m.
    """

    def __init__(self, params: ImpedanceParams = IMPEDANCE_PRESETS["compliant"]):
        self.set_params(params)
        self.x = np.zeros(3)
        self.v = np.zeros(3)
        self.active = False

    def set_params(self, params: ImpedanceParams) -> None:
        self.params = params.clamped()
        self.k = np.array(self.params.stiffness_npm)
        self.m = self.params.mass_kg
        self.d = 2.0 * self.params.damping_ratio * np.sqrt(self.k * self.m)

    @property
    def engaged(self) -> bool:
        """True while the offset is not back at zero (or the law is driven by a force)."""
        if self.active:
            return True
        if not (self.x.any() or self.v.any()):  # at rest (the common case): skip the reductions
            return False
        return float(np.abs(self.x).max()) > 1e-4 or float(np.abs(self.v).max()) > 1e-4

    def step(self, force: np.ndarray, dt: float, return_cap_mps: float) -> None:
        if not self.active and not (self.x.any() or self.v.any()):
            return  # at rest and not driven: the law would compute zeros (this runs every step)
        f = force if self.active else np.zeros(3)
        # Semi-implicit Euler on each axis, with the damper implicit (stable for any D dt / M).
        v = (self.v + dt * (f - self.k * self.x) / self.m) / (1.0 + dt * self.d / self.m)
        speed = float(np.linalg.norm(v))
        back = float(np.dot(v, self.x)) < 0.0  # moving back toward the reference
        cap = min(YIELD_SPEED_MPS, return_cap_mps) if back else YIELD_SPEED_MPS
        if speed > cap:
            v = v * (cap / speed)
        x = self.x + dt * v
        n = float(np.linalg.norm(x))
        if n > MAX_YIELD_M:
            x = x * (MAX_YIELD_M / n)
            v = np.zeros(3)
        if not self.active and float(np.linalg.norm(x)) < 2e-4 and float(np.linalg.norm(v)) < 2e-3:
            x, v = np.zeros(3), np.zeros(3)
        self.x, self.v = x, v

    def absorb(self) -> None:
        """Forget the offset (the reference has been moved to where the arm is)."""
        self.x = np.zeros(3)
        self.v = np.zeros(3)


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
    stop_decel_mps2: float = STOP_DECEL_MPS2
    pos_tol_m: float = 0.002
    orn_tol_rad: float = 0.02
    settle_timeout_s: float = 1.0
    s: float = 0.0
    v: float = 0.0
    state: str = "running"
    reason: str | None = None
    settle_time_s: float = 0.0
    final_error_m: float = math.nan
    ik_done: bool = False
    length: float = field(init=False)
    lin_len: float = field(init=False)
    _path: tuple | None = field(default=None, init=False, repr=False, compare=False)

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
        # The path's constant parts, computed once per move (and again should an end be changed).
        key = (self.start_pos.tobytes(), self.goal_pos.tobytes(), self.start_orn.tobytes(), self.goal_orn.tobytes())
        if self._path is None or self._path[0] != key:
            self._path = (key, self.goal_pos - self.start_pos, SlerpPath(self.start_orn, self.goal_orn))
        _, delta, orn_at = self._path
        pos = self.start_pos + u * delta
        orn = orn_at(u)
        return pos, orn

    @property
    def at_end(self) -> bool:
        return self.s >= self.length


_KINEMATIC_URDFS: dict[str, str] = {}


def kinematic_urdf(urdf: str) -> str:
    """``urdf`` (a path in pybullet_data) without its ``<visual>`` elements, written once per process
    to a temporary file; mesh paths are made absolute. The kinematic copy is never rendered, and its
    links, joints, inertias and collision shapes are the file's own, so its forward and inverse
    kinematics and its collision boxes are those of ``urdf``; loading it skips the visual meshes,
    four fifths of loading the Panda (~55 ms of CPU per episode). ``urdf`` itself when anything
    fails."""
    if urdf in _KINEMATIC_URDFS:
        return _KINEMATIC_URDFS[urdf]
    out = urdf
    try:
        src_path = os.path.join(pybullet_data.getDataPath(), urdf)
        with open(src_path, encoding="utf-8") as fh:
            text = fh.read()
        here = os.path.dirname(os.path.abspath(src_path))
        text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S).replace("package://", here + os.sep)
        tmp = tempfile.mkdtemp(prefix="bt_manip-kin-")
        atexit.register(shutil.rmtree, tmp, True)
        out = os.path.join(tmp, os.path.basename(urdf))
        with open(out, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError:
        out = urdf
    _KINEMATIC_URDFS[urdf] = out
    return out


class KinematicModel:
    """A copy of the robot in its own physics client, used for IK checks without moving the robot
    (loaded without its visual meshes: see :func:`kinematic_urdf`)."""

    def __init__(self, urdf: str, base_pos, base_orn):
        self.client = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.body = p.loadURDF(
            kinematic_urdf(urdf), base_pos, base_orn, useFixedBase=True, physicsClientId=self.client
        )
        info = [p.getJointInfo(self.body, j, physicsClientId=self.client) for j in ARM_JOINTS]
        self.lower = np.array([i[8] for i in info]) + JOINT_MARGIN_RAD
        self.upper = np.array([i[9] for i in info]) - JOINT_MARGIN_RAD

    def set_q(self, q) -> None:
        # One call for the seven joints (a third of the cost of seven resetJointState calls; the
        # same joint positions). This copy is never stepped, so its joint velocities stay zero.
        p.resetJointStatesMultiDof(self.body, ARM_JOINTS, [[float(v)] for v in q], physicsClientId=self.client)

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        self.set_q(q)
        st = p.getLinkState(self.body, TCP_LINK, computeForwardKinematics=1, physicsClientId=self.client)
        return np.array(st[4]), np.array(st[5])

    def points(self, q) -> np.ndarray:
        """World positions of the links that sweep the most (elbow to TCP) at configuration ``q``."""
        self.set_q(q)
        sts = p.getLinkStates(self.body, SWEEP_LINKS, computeForwardKinematics=1, physicsClientId=self.client)
        return np.array([s[4] for s in sts])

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
        self._init_state()

    def reset(self) -> None:
        """Back to the state :meth:`__init__` leaves (joints at home, fingers open, no move, no cap,
        the same motor commands), for a world that is reused (see ``Plant.reuse_worlds``)."""
        c = self.client
        for j, q in zip(ARM_JOINTS, Q_HOME):
            p.resetJointState(self.body, j, q, physicsClientId=c)
        for j in FINGER_JOINTS:
            p.resetJointState(self.body, j, FINGER_MAX_M, physicsClientId=c)
        self._init_state()

    def _init_state(self) -> None:
        self.q_target = np.array(Q_HOME, dtype=float)
        self.motion: Motion | None = None
        self.joint_motion: dict | None = None
        #: Speed cap (m/s) set by the safety monitor every step; skills cannot raise it.
        self.speed_cap_mps = ROBOT_MAX_TCP_SPEED_MPS
        #: Largest finger force (N) any command may use; set by the safety monitor.
        self.grip_force_cap_n = math.inf
        self.halted = False
        #: Set by the safety monitor when it attaches: called with the command's name before every
        #: motor command (:meth:`move_to`, :meth:`move_joints`, :meth:`set_gripper`); it returns None
        #: to let it through, or the reason it is refused (:class:`CommandRefused` is raised). A bare
        #: arm (no monitor, as in calibration scripts) takes every command. Stopping (:meth:`cancel`)
        #: is never refused.
        self.command_gate = None
        #: The impedance law; the monitor sets ``impedance.active`` and :attr:`external_force`.
        self.impedance = Impedance()
        #: External force on the hand (N, world frame) the impedance law yields to.
        self.external_force = np.zeros(3)
        #: Joint targets sent to the motors (the reference plus the impedance offset).
        self.q_cmd = self.q_target.copy()
        self._imp_goal: np.ndarray | None = None
        self._sweep_cache: tuple[bytes, np.ndarray] | None = None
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

    def link_names(self) -> dict[int, str]:
        names = {-1: "panda_link0"}
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            names[j] = p.getJointInfo(self.body, j, physicsClientId=self.client)[12].decode()
        return names

    @property
    def path_speed_mps(self) -> float:
        """Speed the current move is commanded at now: the path speed of a Cartesian move, the
        fastest link's speed of a joint move; 0 when nothing moves."""
        if self.halted:
            return 0.0
        if self.motion is not None and self.motion.state == "running":
            return float(self.motion.v)
        jm = self.joint_motion
        if jm is not None and jm["state"] == "running":
            return float(jm["rate"] * jm.get("v_full", 0.0))
        return 0.0

    @property
    def paused(self) -> bool:
        """True while the safety layer holds the arm (zero speed cap, or yielding to a force)."""
        return self.speed_cap_mps < STANDSTILL_MPS or self.impedance.active

    @property
    def moving(self) -> bool:
        return (self.motion is not None and self.motion.state == "running") or (
            self.joint_motion is not None and self.joint_motion["state"] == "running"
        )

    # -- commands from skills ----------------------------------------------------------------
    def move_to(self, pos, orn, speed_mps: float, accel_mps2: float = 0.5, pos_tol_m: float = 0.002) -> Motion:
        """Start a straight-line move of the TCP to (pos, orn); returns the Motion to poll."""
        self._gate("move_to")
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
        self._gate("move_joints")
        q0 = self.q_target.copy()
        q_goal = np.clip(np.asarray(q_goal, dtype=float), self.lower, self.upper)
        dq = np.abs(q_goal - q0)
        duration = max(float(np.max(dq / (np.array(MAX_JOINT_SPEED_RADPS) * speed_frac))), 0.2)
        self.motion = None
        self.joint_motion = {"q0": q0, "q1": q_goal, "t": 0.0, "T": duration, "state": "running",
                             "settle": 0.0, "rate": 0.0}
        return self.joint_motion

    def _gate(self, what: str) -> None:
        gate = self.command_gate
        if gate is not None:
            why = gate(what)
            if why is not None:
                raise CommandRefused(why)

    def cancel(self) -> None:
        """Stop the current move where the command is now (used when a skill is interrupted)."""
        if self.motion is not None and self.motion.state == "running":
            self.motion.state = "cancelled"
        if self.joint_motion is not None and self.joint_motion["state"] == "running":
            self.joint_motion["state"] = "cancelled"
        self.motion = None
        self.joint_motion = None

    def halt(self) -> None:
        """Emergency stop (category 2): cancel motion and hold the measured position.

        The impedance law stays in force: a held arm still yields to a push above the force limit.
        """
        self.cancel()
        self.halted = True
        self.q_target = self.q()
        self.q_cmd = self.q_target.copy()
        pos, orn = self.tcp_pose()
        self.cmd_pos, self.cmd_orn = pos - self.impedance.x, orn
        self._apply_arm(np.zeros(7))

    def settle_offset(self) -> None:
        """At the end of a yield, take the arm's measured position as the new command, so that the
        servo's own deflection under the push does not spring back toward the person. A held arm
        (emergency stop) or an idle one holds exactly where it is; a paused move keeps the offset,
        which returns to the path no faster than the speed cap allows."""
        if self.halted or not self.moving:
            self.q_target = self.q()
            self.q_cmd = self.q_target.copy()
            self.cmd_pos, self.cmd_orn = self.tcp_pose()
            self.impedance.absorb()
            self._imp_goal = None
            return
        ref_pos, _ = self._reference_pose()
        self.impedance.x = self.tcp_pose()[0] - ref_pos
        self.impedance.v = np.zeros(3)

    def release_halt(self) -> None:
        """Leave the emergency hold (after a reset): the arm keeps holding where it is."""
        if self.halted and self.impedance.engaged:
            self.cmd_pos = self.cmd_pos + self.impedance.x
            self.impedance.absorb()
            self.q_target = self.q_cmd.copy()
        self.halted = False

    def set_gripper(self, width_m: float, force_n: float) -> None:
        """Drive both fingers towards ``width_m`` total opening, each pushing at most ``force_n``
        (and never more than :attr:`grip_force_cap_n`, the task's grip force limit)."""
        self._gate("set_gripper")
        self.gripper_target_m = float(np.clip(width_m, 0.0, 2 * FINGER_MAX_M))
        self.gripper_force_n = float(min(max(0.0, force_n), self.grip_force_cap_n))
        self._apply_gripper()

    def cap_grip_force(self, cap_n: float) -> None:
        """Set the finger force ceiling; a command above it is lowered at once."""
        self.grip_force_cap_n = float(cap_n)
        if self.gripper_force_n > cap_n:
            self.gripper_force_n = float(cap_n)
            self._apply_gripper()

    # -- per-step control ----------------------------------------------------------------------
    def control(self, dt: float) -> None:
        """Called by the plant before every physics step."""
        dq_ff = np.zeros(7)
        if not self.halted:
            if self.motion is not None and self.motion.state == "running":
                dq_ff = self._advance_cartesian(self.motion, dt)
            elif self.joint_motion is not None and self.joint_motion["state"] == "running":
                dq_ff = self._advance_joints(self.joint_motion, dt)
        imp = self.impedance
        if not imp.active and not (imp.x.any() or imp.v.any()):
            # The law at rest and not driven (the common case): it would step nothing and stay
            # disengaged, so the motors get the move's targets (what the general path below does).
            self._imp_goal = None
            self.q_cmd = self.q_target
            self._apply_arm(dq_ff)
            return
        was_engaged = imp.engaged
        imp.step(self.external_force, dt, self.speed_cap_mps)
        if imp.engaged:
            ref_pos, ref_orn = self._reference_pose()
            goal = np.concatenate([ref_pos + imp.x, ref_orn])
            q_prev = self.q_cmd
            # As for a paused move: re-solving IK for a goal that has not moved lets the elbow
            # creep in the null space (measured 6 cm/s while a yielded arm was held), so only a
            # moved goal is solved again.
            if self._imp_goal is None or float(np.abs(goal - self._imp_goal).max()) > 1e-7:
                self.q_cmd = self._limit_sweep(q_prev, self._ik(goal[:3], goal[3:]), YIELD_SPEED_LIMIT_MPS, dt)
                self._imp_goal = goal
            dq_ff = (self.q_cmd - q_prev) / dt
        else:
            self._imp_goal = None
            if was_engaged:
                self._after_yield()
            self.q_cmd = self.q_target
        self._apply_arm(dq_ff)

    def _advance_cartesian(self, m: Motion, dt: float) -> np.ndarray:
        s_prev = m.s
        pos, orn = m.advance(dt, self.speed_cap_mps)
        self.cmd_pos, self.cmd_orn = pos, orn
        q_prev = self.q_target
        if m.s != s_prev or (m.at_end and not self.paused) or not m.ik_done:
            # Re-solving IK for a pose that has not moved lets the elbow creep in the null space
            # (measured 3.5 mm/s during a long pause), so a paused move keeps its joint targets.
            allowed = min(self.speed_cap_mps, max(SWEEP_FACTOR * m.v, SWEEP_FLOOR_MPS))
            self.q_target = self._limit_sweep(q_prev, self._posture(self._ik(pos, orn)), allowed, dt)
            m.ik_done = True
        dq_ff = (self.q_target - q_prev) / dt
        if m.at_end and not self.paused:
            m.settle_time_s += dt
            tpos, torn = self.tcp_pose()
            e = tpos - m.goal_pos
            perr = math.sqrt(e.dot(e))  # np.linalg.norm's value (sqrt of the dot product), bit for bit
            oerr = quat_angle(torn, m.goal_orn)
            m.final_error_m = perr
            if perr <= m.pos_tol_m and oerr <= m.orn_tol_rad:
                m.state = "done"
            elif m.settle_time_s > m.settle_timeout_s:
                m.state = "failed"
                m.reason = "TRACKING"
        return dq_ff

    def _advance_joints(self, jm: dict, dt: float) -> np.ndarray:
        """Advance a joint move, time-scaled so that its TCP speed stays under the speed cap."""
        def q_at(t: float) -> np.ndarray:
            u = min(1.0, t / jm["T"])
            u = u * u * (3 - 2 * u)  # smoothstep: zero speed at both ends
            return jm["q0"] + u * (jm["q1"] - jm["q0"])

        t = jm["t"]
        # Fastest link speed (elbow, wrist, hand, TCP) this move would have at full rate, on the
        # kinematic copy: a joint move may swing the elbow faster than the TCP moves.
        p0 = self.kin.points(q_at(t))
        p1 = self.kin.points(q_at(min(jm["T"], t + dt)))
        v_full = _max_row_norm(p1 - p0) / dt
        jm["v_full"] = v_full
        target = 1.0 if v_full < 1e-6 else min(1.0, self.speed_cap_mps / v_full)
        span = max(v_full, 0.05)
        if target < jm["rate"]:
            jm["rate"] = max(target, jm["rate"] - dt * STOP_DECEL_MPS2 / span)
        else:
            jm["rate"] = min(target, jm["rate"] + dt * 0.5 / span)
        jm["t"] = min(jm["T"], t + dt * jm["rate"])
        q_prev = self.q_target
        self.q_target = q_at(jm["t"])
        dq_ff = (self.q_target - q_prev) / dt
        if jm["t"] >= jm["T"] and not self.paused:
            jm["settle"] += dt
            err = float(np.max(np.abs(self.q() - jm["q1"])))
            if err < 0.01:
                jm["state"] = "done"
                self.cmd_pos, self.cmd_orn = self.tcp_pose()
            elif jm["settle"] > 1.0:
                jm["state"] = "failed"
                self.cmd_pos, self.cmd_orn = self.tcp_pose()
        return dq_ff

    def _reference_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The pose the impedance offset is added to: the move's current point, or the hold pose."""
        if not self.halted and self.joint_motion is not None and self.joint_motion["state"] == "running":
            return self.kin.fk(self.q_target)
        return self.cmd_pos, self.cmd_orn

    def _after_yield(self) -> None:
        """The offset is back at zero: continue from the joint targets the arm has now."""
        jm = self.joint_motion
        if not self.halted and jm is not None and jm["state"] == "running":
            # Re-plan the rest of the joint move from where the arm is (null space may have moved).
            self.move_joints(jm["q1"])
        elif self.motion is None or self.motion.state != "running" or self.halted:
            self.q_target = self.q_cmd.copy()

    def _limit_sweep(self, q_prev: np.ndarray, q_new: np.ndarray, v_max: float, dt: float) -> np.ndarray:
        """Shorten a joint step whose fastest link (elbow to TCP) would move faster than ``v_max``.

        Per-step IK from the current state can jump near joint limits and singularities: a side
        grasp's pre-grasp swung the arm at 1.9 m/s on a 0.25 m/s path before this guard. The step
        is scaled back in joint space; the TCP then lags the path and catches up at the limit.
        """
        key = q_prev.tobytes()
        if self._sweep_cache is not None and self._sweep_cache[0] == key:
            p0 = self._sweep_cache[1]
        else:
            p0 = self.kin.points(q_prev)
        p1 = self.kin.points(q_new)
        v = _max_row_norm(p1 - p0) / dt
        if v > v_max > 0.0:
            q_new = q_prev + (q_new - q_prev) * (v_max / v)
            p1 = self.kin.points(q_new)
        self._sweep_cache = (q_new.tobytes(), p1)
        return q_new

    def _ik(self, pos, orn) -> np.ndarray:
        sol = p.calculateInverseKinematics(
            self.body, TCP_LINK, np.asarray(pos, dtype=float).tolist(), np.asarray(orn, dtype=float).tolist(),
            maxNumIterations=5, residualThreshold=1e-5, physicsClientId=self.client,
        )
        return _CLIP(np.array(sol[:7]), self.lower, self.upper)

    def _posture(self, q: np.ndarray) -> np.ndarray:
        """Pull ``q`` a little toward the home posture in the null space of the TCP Jacobian.

        Per-step IK from the current state leaves the Panda's redundant elbow wherever earlier
        moves pushed it; over a task it drifts (measured: joint 1 at 1.6 rad with the TCP at home,
        a forearm low enough to hit a bottle standing in the tray). The pull does not move the TCP
        (to first order) and acts only while a move advances."""
        fingers = [s[0] for s in p.getJointStates(self.body, FINGER_JOINTS, physicsClientId=self.client)]
        lin, ang = p.calculateJacobian(self.body, TCP_LINK, [0.0, 0.0, 0.0], q.tolist() + fingers,
                                       [0.0] * 9, [0.0] * 9, physicsClientId=self.client)
        J = np.array(lin + ang)[:, :7]
        v = POSTURE_GAIN * (_Q_HOME_ARRAY - q)
        # The null-space projection (I - J+ J) v as v - J^T (J J^T)^-1 J v: the same vector, a 6x6
        # solve instead of an SVD (a quarter of the cost); the SVD only at a singular J.
        try:
            dq = v - J.T @ _solve(J @ J.T, J @ v)
        except np.linalg.LinAlgError:
            dq = v - np.linalg.pinv(J) @ (J @ v)
        return _CLIP(q + dq, self.lower, self.upper)

    def _apply_arm(self, dq_ff: np.ndarray) -> None:
        p.setJointMotorControlArray(
            self.body, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=np.asarray(self.q_cmd, dtype=float).tolist(),
            targetVelocities=dq_ff.tolist(), forces=_FORCES, positionGains=_POSITION_GAINS,
            velocityGains=_VELOCITY_GAINS, physicsClientId=self.client,
        )

    def _apply_gripper(self) -> None:
        half = self.gripper_target_m / 2
        for j in FINGER_JOINTS:
            p.setJointMotorControl2(
                self.body, j, p.POSITION_CONTROL, targetPosition=half, force=self.gripper_force_n,
                maxVelocity=0.1, physicsClientId=self.client,
            )

    # -- planning helpers ------------------------------------------------------------------
    def reachable(self, pos, orn, tol_m: float = 0.002, tol_rad: float = 0.02) -> tuple[bool, float]:
        """Can the TCP reach (pos, orn) within the joint limits? Checked on the kinematic copy, to the
        tolerances a move settles to (:class:`Motion`'s ``pos_tol_m`` and ``orn_tol_rad``): a pose
        reachable only to 3 mm was accepted, and its move could never finish."""
        _, perr, oerr = self.kin.solve(np.asarray(pos), np.asarray(orn), self.q())
        return (perr <= tol_m and oerr <= tol_rad), perr

    def close(self) -> None:
        self.kin.close()
