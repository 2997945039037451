"""``push``: slide an object along the table with the closed fingertips."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from py_trees.common import Status
from pydantic import Field, field_validator

from ..grasping import gripper
from ..plant.geometry import top_down_quat
from ..spec.base import BBReadOf, NodeSpec
from ..types import ObjectEstimate
from .motion import MotionSkill

#: Opening of the closed fingers while pushing (m): fully closed.
CLOSED_M = 0.0
#: Gap between the fingertips and the object's side at the start of the push (m).
START_GAP_M = 0.02


def extent_along(est: ObjectEstimate, d: np.ndarray) -> float:
    """Distance (m) from the object's centre to its side along the horizontal unit vector ``d``."""
    if est.shape == "box":
        c, s = math.cos(est.yaw_rad), math.sin(est.yaw_rad)
        ex, ey = np.array([c, s]), np.array([-s, c])
        return float(abs(d @ ex) * est.size_m["x_m"] / 2 + abs(d @ ey) * est.size_m["y_m"] / 2)
    return float(est.size_m.get("radius_m", 0.03))


class PushSpec(NodeSpec):
    """Push ``object`` ``distance_m`` along ``direction`` with the closed fingertips."""

    object: BBReadOf("ObjectEstimate") = Field(..., description="Blackboard key of the ObjectEstimate of the object to push.")
    direction: tuple[float, float] = Field(..., description="Horizontal direction to push in (x, y; normalised), "
                                           "in the world, or in the object's frame (see frame).")
    frame: Literal["world", "long_side"] = Field("world", description="world: direction in world x, y; long_side: "
                                                 "x along the object's longer horizontal side (as its estimate "
                                                 "fits it), y across it.")
    distance_m: float = Field(0.05, gt=0.0, le=0.25, description="How far to move the object (m).")
    height_m: float | None = Field(None, ge=0.005, le=0.15, description="Fingertip height above the surface the "
                                   "object stands on while pushing (m); default: as low as lets the palm pass 5 mm "
                                   "over the object's top, at least 1 cm.")
    speed_mps: float = Field(0.05, gt=0, le=0.15, description="Speed of the push (m/s).")
    clearance_m: float = Field(0.05, ge=0.02, le=0.2, description="Height above the tallest thing seen on the "
                               "way, to arrive and leave at (m).")

    @field_validator("direction")
    @classmethod
    def _unit(cls, v):
        n = math.hypot(v[0], v[1])
        if n < 1e-6:
            raise ValueError("direction must not be (0, 0)")
        return (v[0] / n, v[1] / n)


class Push(MotionSkill):
    """Closed fingertips down beside the object, opposite ``direction``; along ``direction`` until
    the object has moved ``distance_m``; back 1 cm, and up.

    The hand is turned so that its closing axis is across the push (both fingertips on the
    object's side). Contact is allowed with the pushed object only: a finger or the hand touching
    anything else is a collision stop (``ESTOP``). Before moving, the hand's path is checked against
    what the camera saw (the latest frame): ``NO_ROOM`` when the hand would pass through another
    object's points on the way down or along the push.

    SUCCESS when the push is done and the hand has risen clear; FAILURE with ``NO_ROOM`` (nothing
    moves; also when the object is too tall for the palm to pass over its top with the fingertips
    below 60% of its height), ``IK_UNREACHABLE`` when a pose is out of reach, ``TRACKING`` when the arm cannot follow;
    RUNNING while moving.
    """

    def contact_targets(self) -> set[str]:
        """The pushed object: the only thing the fingers may touch."""
        return {self.read("object").name}

    def plan(self) -> None:
        est: ObjectEstimate = self.read("object")
        s = self.spec
        d = np.array(s.direction, dtype=float)
        if s.frame == "long_side":
            yaw = est.yaw_rad + (0.0 if est.size_m.get("x_m", 0.0) >= est.size_m.get("y_m", 0.0) else math.pi / 2)
            c_, s_ = math.cos(yaw), math.sin(yaw)
            d = np.array([c_ * d[0] - s_ * d[1], s_ * d[0] + c_ * d[1]])
        self.world_dir = d
        c = np.array(est.position_m[:2])
        reach = extent_along(est, d)
        half_tip = gripper.FINGER_HALF_X  # the closed pair's half depth along the push
        # The palm (from 0.035 m behind the TCP up) reaches further ahead than the fingertips: it
        # must pass over the object's top, or it would push the object high up and tip it.
        palm_above_tip = -gripper.PALM[1][2] + gripper.FINGERTIP_BEYOND_TCP_M
        need = est.height_m + 0.005 - palm_above_tip
        h = max(0.01, need) if s.height_m is None else s.height_m
        if h < need - 1e-9 or h > 0.6 * est.height_m:
            why = (f"height_m {h:.3f} m would put the palm against its side (it needs at least {need:.3f} m)"
                   if h < need - 1e-9 else
                   f"the palm clears its top only with the fingertips at {h:.3f} m, over 60% of its "
                   f"{est.height_m:.3f} m height: it would tip")
            self.refuse("NO_ROOM", f"{est.name} is too tall to push with the fingertips: {why}")
            return
        z_tip = est.support_z_m + h
        z_tcp = z_tip + gripper.FINGERTIP_BEYOND_TCP_M
        orn = top_down_quat(math.atan2(-d[0], d[1]))  # closing axis across the push
        start = c - d * (reach + half_tip + START_GAP_M)
        end = start + d * (START_GAP_M + s.distance_m)
        back = end - d * 0.01
        pts = self._others(est)
        tallest = max([est.top_z_m] + ([float(np.max(pts[:, 2]))] if len(pts) else []))
        high = max(tallest + gripper.FINGERTIP_BEYOND_TCP_M + s.clearance_m, z_tcp + s.clearance_m)
        path = [np.array([start[0], start[1], z]) for z in np.linspace(high, z_tcp, 6)] + \
               [np.array([p[0], p[1], z_tcp]) for p in np.linspace(start, end, 8)]
        for p_ in path:
            if gripper.points_inside(pts, p_, orn, CLOSED_M, margin_m=0.005):
                what = self._hit(est, p_, orn)
                self.refuse("NO_ROOM", f"the hand would pass through {what} at "
                            f"{np.round(p_, 3).tolist()} pushing {est.name} along "
                            f"[{d[0]:.2f}, {d[1]:.2f}]")
                return
        poses = {"above the start": np.array([start[0], start[1], high]),
                 "down beside the object": np.array([start[0], start[1], z_tcp]),
                 "end of the push": np.array([end[0], end[1], z_tcp]),
                 "up": np.array([back[0], back[1], high])}
        for label, p_ in poses.items():
            if not self.check_reachable(label, p_, orn):
                return
        self.plant.arm.set_gripper(CLOSED_M, 10.0)
        self.phases = [("above the start", poses["above the start"], orn, 0.2),
                       ("down beside the object", poses["down beside the object"], orn, 0.05),
                       ("push", poses["end of the push"], orn, s.speed_mps),
                       ("back off", np.array([back[0], back[1], z_tcp]), orn, 0.05),
                       ("up", poses["up"], orn, 0.1)]
        self.pushed = est.name

    def _others(self, est: ObjectEstimate) -> np.ndarray:
        from ..perception.points import backproject

        frame = self.plant.last_frame if self.plant.last_frame is not None else self.plant.capture()
        self.frame = frame
        ids = [i for i, (n, cat) in frame.labels.items() if n != est.name and cat not in ("table", "robot", "person")]
        pts = backproject(frame, np.isin(frame.segmentation, ids)) if ids else np.zeros((0, 3))
        return pts[pts[:, 2] > self.plant.table_top_z + 0.003] if len(pts) else pts

    def _hit(self, est: ObjectEstimate, pos, orn) -> str:
        from ..perception.points import backproject

        for i, (n, cat) in self.frame.labels.items():
            if n == est.name or cat in ("table", "robot", "person"):
                continue
            pts = backproject(self.frame, self.frame.segmentation == i)
            if len(pts) and gripper.points_inside(pts, pos, orn, CLOSED_M, margin_m=0.005):
                return n
        return "something the camera saw"

    def on_finished(self) -> Status:
        s = self.spec
        d = self.world_dir
        notes = "; ".join(self.speed_notes())
        self.feedback_message = (f"pushed {self.pushed} {s.distance_m:.3f} m along [{d[0]:.2f}, {d[1]:.2f}]"
                                 + (f" ({notes})" if notes else ""))
        return Status.SUCCESS
