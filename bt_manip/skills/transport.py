"""``transport``: carry the held object, upright, to above a target on a surface."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from py_trees.common import Status
from pydantic import Field, model_validator

from ..perception.points import backproject
from ..plant.geometry import quat_to_matrix, wrap_half_turn
from ..spec.base import AngleRad, BBReadOf, NodeSpec, WorldM
from ..types import Grasp, PlaceTarget
from .carry import object_bottom, object_yaw, tcp_for_object, wrap
from .motion import MotionSkill

#: Gap kept between the held object's bottom and the tallest thing seen under its way across (m).
CLEARANCE_M = 0.03
#: Width added either side of the held object's footprint to the corridor it sweeps across (m).
CORRIDOR_MARGIN_M = 0.03


class TransportSpec(NodeSpec):
    """Carry the object held with ``grasp`` to above ``position_m`` (or a ``target`` from plan_place)."""

    grasp: BBReadOf("Grasp") = Field(..., description="Blackboard key of the grasp the object was taken with (approach.chosen).")
    position_m: tuple[WorldM, WorldM] | None = Field(None, description="Target (x, y) of the object's centre (m), "
                                                   "on the surface it was picked from.")
    target: BBReadOf("PlaceTarget") | None = Field(None, description="Blackboard key of a PlaceTarget (plan_place).")
    yaw_rad: AngleRad | None = Field(None, description="Object yaw at the target (rad), modulo a half turn; "
                                  "default: keep the hand's yaw.")
    carry_height_m: float = Field(0.10, ge=0.0, le=0.4, description="Object bottom above the higher of the two "
                                  "surfaces while moving across (m).")
    hover_m: float = Field(0.02, ge=0.0, le=0.2, description="Object bottom above the target surface at the end (m).")
    speed_mps: float = Field(0.25, gt=0, le=1.0, description="Speed across (m/s).")
    vertical_speed_mps: float = Field(0.10, gt=0, le=0.5, description="Speed up and down (m/s).")

    @model_validator(mode="after")
    def _one_target(self) -> "TransportSpec":
        if (self.position_m is None) == (self.target is None):
            raise ValueError("give exactly one of 'position_m' or 'target'")
        return self


class Transport(MotionSkill):
    """Up to the carry height, across to above the target (turning about the vertical only), down
    to ``hover_m`` above the target surface. The carry height is raised, when needed, so that the
    held object passes :data:`CLEARANCE_M` over the tallest thing the camera saw in its way (the
    corridor its footprint sweeps, :data:`CORRIDOR_MARGIN_M` wider either side; the latest frame,
    objects the camera does not label left out).

    SUCCESS when the object hovers above the target and is still between the fingers; FAILURE with
    ``SLIPPED`` when it leaves the fingers on the way, ``IK_UNREACHABLE`` when a waypoint is out of
    reach, ``TRACKING`` when the arm cannot follow; RUNNING while moving.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("SLIPPED", "IK_UNREACHABLE", "TRACKING")

    def plan(self) -> None:
        g: Grasp = self.read("grasp")
        self.grasp = g
        arm = self.plant.arm
        pos, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()
        start_surface = float(g.meta.get("support_z_m", self.plant.table_top_z))
        closing_goal = None
        if self.spec.target is not None:
            t: PlaceTarget = self.read("target")
            xy, surface = np.array(t.position_m[:2]), float(t.position_m[2])
            yaw_goal = t.yaw_rad if self.spec.yaw_rad is None else self.spec.yaw_rad
            closing_goal = t.closing_yaw_rad if self.spec.yaw_rad is None else None
        else:
            xy, surface = np.array(self.spec.position_m), start_surface
            yaw_goal = self.spec.yaw_rad
        dyaw = 0.0
        if closing_goal is not None:
            y_axis = quat_to_matrix(orn)[:, 1]
            dyaw = wrap_half_turn(closing_goal - math.atan2(y_axis[1], y_axis[0]))
        elif yaw_goal is not None:
            dyaw = wrap(yaw_goal - object_yaw(orn, g))
            if abs(dyaw) > math.pi / 2:  # a half turn gives the same footprint: turn the shorter way
                dyaw = wrap(dyaw + math.pi)
        bottom = object_bottom(pos, orn, g)
        carry_z = max(bottom[2], max(start_surface, surface) + self.spec.carry_height_m)
        if self.spec.target is not None:  # clear what is already in the container, too
            carry_z = max(carry_z, float(t.meta.get("obstacle_top_z_m", surface)) + CLEARANCE_M)
        self.held = self.plant.grasped_body()
        if self.held is None:
            self.refuse("SLIPPED", "nothing is held between the fingers")
            return
        self.cleared = None
        over = self._tallest_on_the_way(bottom[:2], xy, float(g.meta.get("object_radius_m", g.width_m / 2)))
        if over is not None and over[0] + CLEARANCE_M > carry_z:
            carry_z = over[0] + CLEARANCE_M
            self.cleared = over
        up, _ = tcp_for_object([bottom[0], bottom[1], carry_z], orn, g)
        across, orn2 = tcp_for_object([xy[0], xy[1], carry_z], orn, g, dyaw)
        down, _ = tcp_for_object([xy[0], xy[1], surface + self.spec.hover_m], orn, g, dyaw)
        for label, p_, o_ in (("carry height", up, orn), ("above target", across, orn2), ("hover", down, orn2)):
            if not self.check_reachable(label, p_, o_):
                return
        rise = "up to carry height"
        if self.cleared is not None:
            rise += f" (over {self.cleared[1]}, seen up to z {self.cleared[0]:.3f} m)"
        self.phases = [(rise, up, orn, self.spec.vertical_speed_mps),
                       ("across", across, orn2, self.spec.speed_mps),
                       ("down to hover", down, orn2, self.spec.vertical_speed_mps)]

    def _tallest_on_the_way(self, start_xy, goal_xy, radius_m: float):
        """(top z, name) of the tallest thing the camera saw in the corridor the held object sweeps
        from ``start_xy`` to ``goal_xy`` (its footprint radius plus :data:`CORRIDOR_MARGIN_M` either
        side), or None. From the latest camera frame (the one detect_object took; one is taken if
        there is none), leaving out the robot, the held object, the table and people (people are
        the separation monitor's). The frame may be older than the carry: what moved since is not
        seen."""
        frame = self.plant.last_frame if self.plant.last_frame is not None else self.plant.capture()
        skip = {i for i, (_, cat) in frame.labels.items() if cat in ("robot", "table", "person")} | {self.held}
        a, b = np.asarray(start_xy, dtype=float), np.asarray(goal_xy, dtype=float)
        d = b - a
        best = None
        for i, (name, _) in frame.labels.items():
            if i in skip:
                continue
            mask = frame.segmentation == i
            if not mask.any():
                continue
            pts = backproject(frame, mask)
            if len(pts) == 0:
                continue
            u = np.clip(((pts[:, :2] - a) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
            near = np.linalg.norm(pts[:, :2] - (a + u[:, None] * d), axis=1) <= radius_m + CORRIDOR_MARGIN_M
            if near.any():
                top = float(pts[near, 2].max())
                if best is None or top > best[0]:
                    best = (top, name)
        return best

    def _lost(self) -> Status | None:
        if self.plant.grasped_body() != self.held:
            return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers during transport")
        return None

    def check_during(self, label: str):
        return self._lost()

    def on_finished(self) -> Status:
        return self._lost() or Status.SUCCESS
