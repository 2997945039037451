"""The person who takes an object from the robot: a kinematic hand that reaches and pulls.

The hand is a box moved kinematically (reset every physics step). A kinematic body that touched the
object would push it with infinite mass and fake a pull, so the hand never touches it: it stops
``hand_gap_m`` short of the object, on the side it will pull towards, and the pull is applied as an
external force on the object, along ``pull_direction``, ramping to a randomised peak. When the
robot lets go, the hand closes on the object (a fixed constraint) and carries it back to rest.

States: ``rest`` -> ``reach`` (once the robot offers: an object held still in the fingers within
``reach_radius_m``, with the safety monitor's handover hold set) -> ``wait`` (``delay_s``) ->
``pull`` -> ``holding`` (released: the hand has the object) -> back at rest. ``behaviour: push``
pushes towards the robot instead of pulling; ``idle`` reaches and never pulls.

Ground truth for success criteria and logs: :attr:`t_pull_start`, :attr:`t_threshold` (the pull
first at the handover threshold), :attr:`t_release`, :attr:`force_at_release_n`,
:attr:`caught`.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from .scene import HandoverPartnerSpec

G = 9.81


def _sample(rng: np.random.Generator, v) -> float:
    return float(rng.uniform(v[0], v[1])) if isinstance(v, tuple) else float(v)


class HandoverPartner:
    """Step hook that animates the person's hand (see the module docstring)."""

    def __init__(self, plant, spec: HandoverPartnerSpec, rng: np.random.Generator):
        self.plant = plant
        self.spec = spec
        c = plant.client
        self.client = c
        d = np.array(spec.pull_direction, dtype=float)
        self.pull_dir = d / np.linalg.norm(d)
        self.rest = np.array(spec.rest_position_m, dtype=float)
        self.delay_s = _sample(rng, spec.delay_s)
        self.peak_n = _sample(rng, spec.pull_force_n)
        self.ramp_s = max(1e-3, _sample(rng, spec.ramp_s))
        half = [s / 2 for s in spec.size_m]
        # Hand frame: x along the pull (palm facing the object), y across, z up.
        yaw = math.atan2(self.pull_dir[1], self.pull_dir[0])
        self.orn = p.getQuaternionFromEuler([0, 0, yaw])
        self.half_thick = half[0]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.95, 0.75, 0.6, 1.0), physicsClientId=c)
        self.body = p.createMultiBody(0.0, col, vis, self.rest.tolist(), self.orn, physicsClientId=c)
        self.pos = self.rest.copy()
        self.state = "rest"
        self.obj: int | None = None
        self.still_s = 0.0
        self.t_state = 0.0
        self.constraint: int | None = None
        self.applied_n = 0.0
        self.t_pull_start: float | None = None
        self.t_threshold: float | None = None
        self.t_release: float | None = None
        self.force_at_release_n: float | None = None
        self.caught = False

    # -- helpers ---------------------------------------------------------------------------
    def _obj_pose(self):
        pos, orn = p.getBasePositionAndOrientation(self.obj, physicsClientId=self.client)
        return np.array(pos), orn

    def _obj_radius(self) -> float:
        lo, hi = p.getAABB(self.obj, -1, physicsClientId=self.client)
        lo, hi = np.array(lo), np.array(hi)
        ext = (hi - lo) / 2
        return float(abs(ext[0] * self.pull_dir[0]) + abs(ext[1] * self.pull_dir[1]))

    def _obj_centre(self) -> np.ndarray:
        lo, hi = p.getAABB(self.obj, -1, physicsClientId=self.client)
        return (np.array(lo) + np.array(hi)) / 2

    def _hand_goal(self) -> np.ndarray:
        return self._obj_centre() + self.pull_dir * (self._obj_radius() + self.spec.hand_gap_m + self.half_thick)

    def _move_towards(self, goal: np.ndarray, dt: float) -> float:
        d = goal - self.pos
        n = float(np.linalg.norm(d))
        step = self.spec.reach_speed_mps * dt
        self.pos = goal.copy() if n <= step else self.pos + d / n * step
        p.resetBasePositionAndOrientation(self.body, self.pos.tolist(), self.orn, physicsClientId=self.client)
        return max(0.0, n - step)

    def threshold_n(self) -> float:
        m = p.getDynamicsInfo(self.obj, -1, physicsClientId=self.client)[0] if self.obj is not None else 0.0
        return max(5.0, 0.3 * m * G)

    def _released(self) -> bool:
        left, right = self.plant.finger_contacts()
        return self.obj not in left and self.obj not in right

    # -- the step hook ---------------------------------------------------------------------
    def __call__(self, plant) -> None:
        dt = plant.dt
        t = plant.sim_time
        self.applied_n = 0.0
        if self.state == "rest":
            held = plant.grasped_body()
            offered = plant.safety is None or getattr(plant.safety, "handover_hold", False)
            if held is not None and offered:
                self.obj = held
                pos, _ = self._obj_pose()
                vel = np.array(p.getBaseVelocity(held, physicsClientId=self.client)[0])
                near = float(np.linalg.norm(pos - self.rest)) <= self.spec.reach_radius_m
                self.still_s = self.still_s + dt if (near and np.linalg.norm(vel) < 0.01) else 0.0
                if self.still_s >= 0.2:
                    self.state, self.t_state = "reach", t
            else:
                self.still_s = 0.0
        elif self.state == "reach":
            if self._move_towards(self._hand_goal(), dt) < 1e-4:
                self.state, self.t_state = "wait", t
        elif self.state == "wait":
            self._move_towards(self._hand_goal(), dt)
            if self.spec.behaviour != "idle" and t - self.t_state >= self.delay_s:
                self.state, self.t_state = "pull", t
                self.t_pull_start = t
        elif self.state == "pull":
            if self._released():
                self.t_release = t
                self.force_at_release_n = self.last_force_n
                self._catch()
                return
            self._move_towards(self._hand_goal(), dt)
            f = self.peak_n * min(1.0, (t - self.t_state) / self.ramp_s)
            direction = self.pull_dir if self.spec.behaviour == "take" else -self.pull_dir
            p.applyExternalForce(self.obj, -1, (direction * f).tolist(), self._obj_centre().tolist(),
                                 p.WORLD_FRAME, physicsClientId=self.client)
            self.applied_n = f
            self.last_force_n = f
            if self.spec.behaviour == "take" and self.t_threshold is None and f >= self.threshold_n():
                self.t_threshold = t
        elif self.state == "holding":
            self._move_towards(self.rest, dt)
        if self.state in ("rest", "reach", "wait") and self.obj is not None and self.t_release is None:
            if self.state != "rest" and self._released() and plant.grasped_body() != self.obj:
                # Dropped by the robot without a pull: the hand does not catch it.
                self.t_release = t
                self.force_at_release_n = 0.0
                self.state = "missed"

    last_force_n = 0.0

    def _catch(self) -> None:
        hp, ho = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        op, oo = p.getBasePositionAndOrientation(self.obj, physicsClientId=self.client)
        inv_p, inv_o = p.invertTransform(hp, ho)
        rel_p, rel_o = p.multiplyTransforms(inv_p, inv_o, op, oo)
        self.constraint = p.createConstraint(self.body, -1, self.obj, -1, p.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0],
                                             rel_o, physicsClientId=self.client)
        p.changeConstraint(self.constraint, maxForce=200, physicsClientId=self.client)
        self.caught = True
        self.state = "holding"

    def report(self) -> dict:
        r = lambda v: None if v is None else round(float(v), 4)  # noqa: E731
        return {"state": self.state, "behaviour": self.spec.behaviour, "peak_pull_n": round(self.peak_n, 3),
                "ramp_s": round(self.ramp_s, 3), "delay_s": round(self.delay_s, 3), "t_pull_start_s": r(self.t_pull_start),
                "t_threshold_s": r(self.t_threshold), "t_release_s": r(self.t_release),
                "force_at_release_n": r(self.force_at_release_n), "caught": self.caught}
