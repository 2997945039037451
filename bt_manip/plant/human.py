"""People in scenes: a body that walks a scripted path, reaches toward the robot, or pushes it.

A scene's ``humans:`` block lists people; each follows its ``path`` (wait, walk, reach, push) from
the start of the run, randomised per episode by the seed (``jitter_m`` on positions, ``[low, high]``
ranges on times). Geometry: a torso-and-legs capsule with a head, an upper arm and a forearm
(kinematic: their poses are set every physics step), and a hand (a dynamic sphere pulled by a
force-limited constraint, so that it pushes with a bounded force instead of the infinite mass of a
kinematic body). Every body's id goes into ``plant.human_body_ids``: the safety monitor measures the
distance from these to the robot.

The path advances in sim time, one physics step at a time (the plant runs :meth:`Human.update` as a
step hook). A reach moves the hand toward the robot's TCP and stops it ``clearance_m`` away from the
nearest robot part (or at arm's length), holds, and pulls back. A push drives the hand ``depth_m``
past the robot's TCP or hand as they were at the start of the push, like an arm with a finite
stiffness: against a robot that does not give way the force rises at ``force_rate_nps``, up to
``max_force_n``; a robot that yields takes the force off.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

import numpy as np
import pybullet as p
from pydantic import Field, field_validator, model_validator

from ..spec.base import SceneM, Spec
from .panda import HAND_LINK

if TYPE_CHECKING:  # pragma: no cover
    from .plant import Plant

Range = tuple[float, float]
#: A floor point or a world point (m), each coordinate within 10 m of the origin.
Vec2 = tuple[SceneM, SceneM]
Vec3 = tuple[SceneM, SceneM, SceneM]
#: Longest wait or hold of one path step (s): far beyond any episode's sim-time limit.
MAX_STEP_S = 3600.0

UPPER_ARM_M = 0.30
FOREARM_M = 0.27
HAND_RADIUS_M = 0.05
HAND_MASS_KG = 0.4
#: The hand's pull while it only moves (N): enough to carry its weight and follow the path.
HAND_FREE_FORCE_N = 15.0
SKIN = (0.93, 0.76, 0.62, 1.0)
CLOTH = (0.25, 0.35, 0.55, 1.0)


class PathStep(Spec):
    """One step of a person's path; give exactly one of ``wait_s``, ``walk_to_m``, ``reach``, ``push``."""

    wait_s: float | Range | None = Field(None, description="Stand still this long (s), or a [low, high] range.")
    walk_to_m: Vec2 | None = Field(None, description="Walk to this floor point (x, y) in m.")
    reach: Literal["tcp", "hand"] | Vec3 | None = Field(
        None, description="Reach toward the robot's TCP ('tcp'), its hand ('hand') or a world point, "
        "hold, pull back.")
    push: Literal["tcp", "hand"] | None = Field(
        None, description="Push the robot at its TCP ('tcp') or the middle of its hand ('hand'), hold, "
        "pull back.")
    speed_mps: float = Field(1.0, gt=0, le=2.5, description="Walking speed, or the hand's speed (m/s).")
    clearance_m: float = Field(0.2, ge=0.0, le=1.0, description="Reach: stop the hand this far from the robot (m).")
    hold_s: float | Range = Field(1.0, description="Reach/push: hold the hand there this long (s).")
    depth_m: float = Field(0.15, gt=0, le=0.4, description="Push: drive the hand this far past the TCP (m).")
    force_rate_nps: float = Field(40.0, gt=0, le=1000, description="Push: rise of the force against a robot that "
                                  "does not give way (N/s).")
    max_force_n: float = Field(120.0, gt=0, le=400, description="Push: largest force of the hand (N).")

    @model_validator(mode="after")
    def _one_action(self) -> "PathStep":
        given = [k for k in ("wait_s", "walk_to_m", "reach", "push") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("a path step needs exactly one of wait_s, walk_to_m, reach, push "
                             f"(got {', '.join(given) or 'none'})")
        return self

    @field_validator("wait_s", "hold_s")
    @classmethod
    def _durations(cls, v):
        # A field validator: the error points at the field's own line:col.
        if isinstance(v, tuple) and not 0 <= v[0] <= v[1] <= MAX_STEP_S:
            raise ValueError(f"range [{v[0]}, {v[1]}] must have 0 <= low <= high <= {MAX_STEP_S:g} s")
        if isinstance(v, (int, float)) and not 0 <= v <= MAX_STEP_S:
            raise ValueError(f"must be in [0, {MAX_STEP_S:g}] s (got {v})")
        return v

    @property
    def action(self) -> str:
        return next(k for k in ("wait_s", "walk_to_m", "reach", "push") if getattr(self, k) is not None)


class HumanSpec(Spec):
    """A person: where they stand at the start, their height, and the path they follow."""

    name: str = Field(..., pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="Name, for logs.")
    start_m: Vec2 = Field(..., description="Floor point (x, y) where the person stands at t = 0 (m).")
    height_m: float = Field(1.75, ge=1.4, le=2.1, description="Body height (m).")
    hand: Literal["left", "right"] = Field("right", description="The hand that reaches or pushes.")
    jitter_m: float = Field(0.0, ge=0.0, le=0.5, description="Per-episode random offset of the start "
                            "and every walk target, uniform within +-jitter_m in x and y (m).")
    path: tuple[PathStep, ...] = Field((), description="What the person does, in order.")


def _sample(rng: np.random.Generator, v) -> float:
    if isinstance(v, tuple):
        return float(rng.uniform(v[0], v[1]))
    return float(v)


def _quat_z_to(d) -> list[float]:
    """Quaternion turning the z axis onto the direction ``d`` (plain floats: this runs every step)."""
    x, y, z = float(d[0]), float(d[1]), float(d[2])
    n = math.sqrt(x * x + y * y + z * z) + 1e-12
    x, y, z = x / n, y / n, z / n
    if z < -0.999999:
        return [1.0, 0.0, 0.0, 0.0]
    s = math.sqrt((1 + z) * 2)
    return [-y / s, x / s, 0.0, s / 2]  # axis = z x d = (-y, x, 0)


def _move_toward(cur: np.ndarray, goal: np.ndarray, step: float) -> tuple[np.ndarray, bool]:
    d = goal - cur
    n = float(np.linalg.norm(d))
    if n <= step:
        return goal.copy(), True
    return cur + d * (step / n), False


class Human:
    """One person in the plant, moved at every physics step by :meth:`update`."""

    def __init__(self, plant: "Plant", spec: HumanSpec, rng: np.random.Generator):
        self.plant = plant
        self.spec = spec
        c = self.client = plant.client
        h = spec.height_m
        j = spec.jitter_m
        self.pos = np.array(spec.start_m, dtype=float) + rng.uniform(-j, j, 2)
        # Each step's random values are drawn now, so the path is fixed for the episode.
        self.steps: list[dict] = []
        for st in spec.path:
            row = {"spec": st, "action": st.action}
            if st.wait_s is not None:
                row["duration"] = _sample(rng, st.wait_s)
            if st.walk_to_m is not None:
                row["goal"] = np.array(st.walk_to_m, dtype=float) + rng.uniform(-j, j, 2)
            row["hold"] = _sample(rng, st.hold_s)
            self.steps.append(row)
        self.index = 0
        self.phase = "start"
        self.phase_t = 0.0
        self.yaw = math.atan2(-self.pos[1], -self.pos[0])  # facing the robot base
        self.shoulder_z = 0.82 * h
        self.side = -1.0 if spec.hand == "right" else 1.0
        #: Highest speed (m/s) of any part of this person, for the monitor's distance bounds.
        self.max_speed_mps = max([2.0] + [2.0 * s.speed_mps for s in spec.path])

        r_torso = 0.16
        bottom, top = 0.10, self.shoulder_z + 0.02
        self.torso_len = top - bottom - 2 * r_torso
        self.torso_mid_z = (top + bottom) / 2
        col_t = p.createCollisionShape(p.GEOM_CAPSULE, radius=r_torso, height=self.torso_len, physicsClientId=c)
        vis_t = p.createVisualShape(p.GEOM_CAPSULE, radius=r_torso, length=self.torso_len, rgbaColor=CLOTH,
                                    physicsClientId=c)
        col_h = p.createCollisionShape(p.GEOM_SPHERE, radius=0.11, physicsClientId=c)
        vis_h = p.createVisualShape(p.GEOM_SPHERE, radius=0.11, rgbaColor=SKIN, physicsClientId=c)
        head_dz = h - 0.11 - self.torso_mid_z
        self.torso = p.createMultiBody(
            0, col_t, vis_t, self._torso_pos(), physicsClientId=c,
            linkMasses=[0], linkCollisionShapeIndices=[col_h], linkVisualShapeIndices=[vis_h],
            linkPositions=[[0, 0, head_dz]], linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0], linkJointTypes=[p.JOINT_FIXED], linkJointAxis=[[0, 0, 1]],
        )
        self.upper = self._capsule(0.045, UPPER_ARM_M - 0.09, CLOTH)
        self.fore = self._capsule(0.04, FOREARM_M - 0.08, SKIN)
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=HAND_RADIUS_M, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=HAND_RADIUS_M, rgbaColor=SKIN, physicsClientId=c)
        self.hand_target = self._rest_hand()
        self.hand = p.createMultiBody(HAND_MASS_KG, col, vis, self.hand_target.tolist(), physicsClientId=c)
        p.changeDynamics(self.hand, -1, lateralFriction=0.8, linearDamping=0.5, angularDamping=0.5,
                         physicsClientId=c)
        self.cid = p.createConstraint(self.hand, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                      self.hand_target.tolist(), physicsClientId=c)
        self.hand_force_n = HAND_FREE_FORCE_N
        p.changeConstraint(self.cid, self.hand_target.tolist(), maxForce=self.hand_force_n, physicsClientId=c)
        self.bodies = [self.torso, self.upper, self.fore, self.hand]
        for i, a in enumerate(self.bodies):  # the parts of one person do not collide with each other
            for b in self.bodies[i + 1:]:
                p.setCollisionFilterPair(a, b, -1, -1, 0, physicsClientId=c)
                if a == self.torso:
                    p.setCollisionFilterPair(a, b, 0, -1, 0, physicsClientId=c)
        self.touching = False
        self._pose_body()

    # -- geometry ----------------------------------------------------------------------------
    def _capsule(self, radius: float, length: float, rgba) -> int:
        c = self.client
        col = p.createCollisionShape(p.GEOM_CAPSULE, radius=radius, height=length, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_CAPSULE, radius=radius, length=length, rgbaColor=rgba, physicsClientId=c)
        return p.createMultiBody(0, col, vis, [0, 0, -5], physicsClientId=c)

    def _torso_pos(self) -> list[float]:
        return [float(self.pos[0]), float(self.pos[1]), self.torso_mid_z]

    def _facing(self) -> np.ndarray:
        return np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])

    def shoulder(self) -> np.ndarray:
        c, sn = math.cos(self.yaw), math.sin(self.yaw)
        k = 0.2 * self.side  # to the person's right (or left), and a little forward
        return np.array([self.pos[0] - k * sn + 0.03 * c, self.pos[1] + k * c + 0.03 * sn, self.shoulder_z])

    def _rest_hand(self) -> np.ndarray:
        return self.shoulder() + 0.08 * self._facing() + np.array([0.0, 0.0, -(UPPER_ARM_M + FOREARM_M) + 0.02])

    def hand_position(self) -> np.ndarray:
        return np.array(p.getBasePositionAndOrientation(self.hand, physicsClientId=self.client)[0])

    def _clamp_reach(self, target: np.ndarray) -> np.ndarray:
        s = self.shoulder()
        d = target - s
        n = float(np.linalg.norm(d))
        reach = UPPER_ARM_M + FOREARM_M - 0.005
        return target if n <= reach else s + d * (reach / n)

    def _elbow(self, s: np.ndarray, hnd: np.ndarray) -> np.ndarray:
        d = hnd - s
        n0 = float(np.linalg.norm(d))
        n = min(max(n0, 1e-6), UPPER_ARM_M + FOREARM_M - 1e-6)
        u = d / (n0 + 1e-12)
        a = (UPPER_ARM_M ** 2 - FOREARM_M ** 2 + n * n) / (2 * n)
        hgt = math.sqrt(max(0.0, UPPER_ARM_M ** 2 - a * a))
        c, sn = math.cos(self.yaw), math.sin(self.yaw)
        hint = np.array([-0.5 * self.side * sn, 0.5 * self.side * c, -1.0])  # down, and outward
        b = hint - float(hint @ u) * u
        nb = float(np.linalg.norm(b))
        if nb < 1e-6:
            b = np.array([0.0, 0.0, -1.0]) - u[2] * u
            nb = float(np.linalg.norm(b)) + 1e-12
        return s + a * u + (hgt / nb) * b

    def _segment(self, body: int, a: np.ndarray, b: np.ndarray, vel: np.ndarray) -> None:
        c = self.client
        p.resetBasePositionAndOrientation(body, ((a + b) / 2).tolist(), _quat_z_to(b - a), physicsClientId=c)
        p.resetBaseVelocity(body, vel.tolist(), [0, 0, 0], physicsClientId=c)

    def _pose_body(self, vel: np.ndarray | None = None) -> None:
        c = self.client
        vel = np.zeros(3) if vel is None else vel
        q = p.getQuaternionFromEuler([0, 0, self.yaw])
        p.resetBasePositionAndOrientation(self.torso, self._torso_pos(), q, physicsClientId=c)
        p.resetBaseVelocity(self.torso, vel.tolist(), [0, 0, 0], physicsClientId=c)
        s = self.shoulder()
        hnd = self.hand_position()
        e = self._elbow(s, self._clamp_reach(hnd))
        self._segment(self.upper, s, e, vel)
        # The forearm ends just behind the hand it carries, so only the hand touches things.
        d = hnd - e
        n = float(np.linalg.norm(d))
        u = d / n if n > 1e-6 else np.array([0.0, 0.0, -1.0])
        end = hnd - (HAND_RADIUS_M + 0.01) * u
        self._segment(self.fore, end - (FOREARM_M - 0.06) * u, end, vel)

    def _set_hand(self, target: np.ndarray, force_n: float) -> None:
        self.hand_target = target
        self.hand_force_n = force_n
        p.changeConstraint(self.cid, target.tolist(), maxForce=force_n, physicsClientId=self.client)

    def _clearance(self, limit: float) -> float:
        """Distance (m) from the hand to the nearest robot part, up to ``limit``."""
        pts = p.getClosestPoints(self.hand, self.plant.robot, limit, physicsClientId=self.client)
        return min((pt[8] for pt in pts), default=limit)

    def _touching_robot(self) -> bool:
        return bool(p.getContactPoints(bodyA=self.hand, bodyB=self.plant.robot, physicsClientId=self.client))

    # -- the script --------------------------------------------------------------------------
    def update(self, plant: "Plant") -> None:
        """Advance the path by one physics step (a plant step hook)."""
        dt = plant.dt
        self.phase_t += dt
        vel = np.zeros(3)
        if self.index >= len(self.steps):
            self._set_hand(self._rest_hand(), HAND_FREE_FORCE_N)
            self._pose_body()
            return
        row = self.steps[self.index]
        st: PathStep = row["spec"]
        act = row["action"]
        done = False
        if act == "wait_s":
            done = self.phase_t >= row["duration"]
            self._set_hand(self._rest_hand(), HAND_FREE_FORCE_N)
        elif act == "walk_to_m":
            new, done = _move_toward(self.pos, row["goal"], st.speed_mps * dt)
            d = new - self.pos
            if np.linalg.norm(d) > 1e-9:
                self.yaw = math.atan2(d[1], d[0])
                vel = np.array([d[0], d[1], 0.0]) / dt
            self.pos = new
            if done:
                self._face_robot()
            self._set_hand(self._rest_hand(), HAND_FREE_FORCE_N)
        elif act == "reach":
            done = self._reach(row, st, dt)
        else:
            done = self._push(row, st, dt)
        self._pose_body(vel)
        if done:
            self.index += 1
            self.phase = "start"
            self.phase_t = 0.0

    def _face_robot(self) -> None:
        tcp, _ = self.plant.arm.tcp_pose()
        self.yaw = math.atan2(tcp[1] - self.pos[1], tcp[0] - self.pos[0])

    def _goal_point(self, st: PathStep) -> np.ndarray:
        where = st.push if st.push is not None else st.reach
        if where == "tcp":
            return self.plant.arm.tcp_pose()[0]
        if where == "hand":  # the middle of the hand, below the wrist's force sensor
            st_ = p.getLinkState(self.plant.robot, HAND_LINK, computeForwardKinematics=1, physicsClientId=self.client)
            return 0.5 * (np.array(st_[4]) + self.plant.arm.tcp_pose()[0])
        return np.array(where, dtype=float)

    def _reach(self, row: dict, st: PathStep, dt: float) -> bool:
        if self.phase == "start":
            self._face_robot()
            self.phase, self.phase_t = "out", 0.0
        if self.phase == "out":
            goal = self._clamp_reach(self._goal_point(st))
            new, arrived = _move_toward(self.hand_target, goal, st.speed_mps * dt)
            near = self._clearance(st.clearance_m + 0.05) <= st.clearance_m
            if near or arrived:
                self.phase, self.phase_t = "hold", 0.0
            else:
                self._set_hand(new, HAND_FREE_FORCE_N)
        elif self.phase == "hold":
            if self.phase_t >= row["hold"]:
                self.phase, self.phase_t = "back", 0.0
        elif self.phase == "back":
            new, arrived = _move_toward(self.hand_target, self._rest_hand(), st.speed_mps * dt)
            self._set_hand(new, HAND_FREE_FORCE_N)
            return arrived
        return False

    def _push(self, row: dict, st: PathStep, dt: float) -> bool:
        """The hand's target advances at ``speed_mps``; the hand follows it like a person's arm, with
        a stiffness of force_rate / speed (N/m) on the lag, capped at ``max_force_n``. Against an
        arm that holds still, the lag grows at the hand's speed and the force rises at
        ``force_rate_nps``; an arm that yields faster than the hand moves takes the force off."""
        if self.phase == "start":
            self._face_robot()
            tcp = self._goal_point(st)
            d = tcp - self.shoulder()
            d[2] = 0.0
            d = d / (np.linalg.norm(d) + 1e-12)
            row["end"] = tcp + st.depth_m * d
            row["pre"] = self._clamp_reach(tcp - 0.25 * d)  # level with the goal, in front of it
            self.phase, self.phase_t = "pre", 0.0
        if self.phase == "pre":  # raise the hand to the height of the push first
            new, arrived = _move_toward(self.hand_target, row["pre"], st.speed_mps * 2 * dt)
            self._set_hand(new, HAND_FREE_FORCE_N)
            if arrived:
                self.phase = "out"
            return False
        if self.phase in ("out", "hold"):
            if self.phase == "out":
                new, arrived = _move_toward(self.hand_target, row["end"], st.speed_mps * dt)
                if arrived:
                    self.phase = "hold"
                    row["hold_t0"] = self.phase_t
            else:
                new = self.hand_target
                if self.phase_t - row["hold_t0"] >= row["hold"]:
                    self.phase = "back"
            lag = float(np.linalg.norm(new - self.hand_position()))
            stiffness = st.force_rate_nps / st.speed_mps
            self._set_hand(new, min(st.max_force_n, HAND_FREE_FORCE_N + stiffness * lag))
            return False
        new, arrived = _move_toward(self.hand_target, self._rest_hand(), st.speed_mps * dt)
        self._set_hand(new, HAND_FREE_FORCE_N)
        return arrived


def add_humans(plant: "Plant") -> list[Human]:
    """Create the scene's people in ``plant``; register their bodies and their step hook."""
    specs = getattr(plant.spec, "humans", ()) or ()
    rng = np.random.default_rng([plant.seed, 0x48554D])  # independent of the objects' draws
    humans = [Human(plant, s, rng) for s in specs]
    for h in humans:
        plant.human_body_ids.extend(h.bodies)
        plant.step_hooks.append(h.update)
    return humans
