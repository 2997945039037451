"""``plan_grasp``: antipodal grasp candidates from an object estimate."""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from pydantic import Field

from ..plant.geometry import top_down_quat, wrap_half_turn
from ..plant.panda import FINGER_MAX_M
from ..spec.base import BBRead, BBWrite, NodeSpec
from .base import Skill
from .types import Grasp, ObjectEstimate

#: Usable finger length below the TCP before the palm touches the object (m).
FINGER_DEPTH_M = 0.035


class PlanGraspSpec(NodeSpec):
    """Plan antipodal grasps for the object in ``object`` and write a ranked list to ``output``."""

    object: BBRead = Field(..., description="Blackboard key holding an ObjectEstimate.")
    output: BBWrite = Field(..., description="Blackboard key that receives the ranked grasp list.")
    depth_m: float = Field(0.03, gt=0, le=FINGER_DEPTH_M, description="Grasp depth below the object's top (m).")
    clearance_m: float = Field(0.004, ge=0.0, le=0.02, description="Free gap needed on each side of the object when open (m).")


class PlanGrasp(Skill):
    """Top-down antipodal grasps across the object's narrowest horizontal dimension.

    SUCCESS when at least one candidate fits the 80 mm stroke (the list, best first, is written to
    ``output``); FAILURE with ``NO_GRASP`` when the object is wider than the gripper everywhere.
    Never RUNNING.
    """

    def poll(self) -> Status:
        est: ObjectEstimate = self.read("object")
        cands = self.candidates(est)
        if not cands:
            return self.fail("NO_GRASP", f"{est.name}: no antipodal grasp fits the {2 * FINGER_MAX_M * 1000:.0f} mm stroke")
        self.write("output", cands)
        best = cands[0]
        self.feedback_message = (f"{len(cands)} grasps [best width {best.width_m:.3f} m, "
                                 f"quality {best.quality:.2f}]")
        return Status.SUCCESS

    def candidates(self, est: ObjectEstimate) -> list[Grasp]:
        x, y, z = est.position_m
        top = est.top_z_m
        depth = min(self.spec.depth_m, 0.6 * est.height_m)
        gz = max(top - depth, est.support_z_m + 0.01)
        radial = math.atan2(y, x)  # direction from the robot base
        out: list[Grasp] = []
        if est.shape == "cylinder":
            widths = [(2 * est.size_m["radius_m"], wrap_half_turn(radial + math.pi / 2))]
        elif est.shape == "box":
            widths = [(est.size_m["y_m"], wrap_half_turn(est.yaw_rad + math.pi / 2)),
                      (est.size_m["x_m"], wrap_half_turn(est.yaw_rad))]
        else:
            widths = []
        for width, yaw in widths:
            if width + 2 * self.spec.clearance_m > 2 * FINGER_MAX_M:
                continue
            # Prefer narrow grasps (more stroke to spare) and closing across the radial direction.
            spare = (2 * FINGER_MAX_M - width) / (2 * FINGER_MAX_M)
            align = abs(math.cos(yaw - (radial + math.pi / 2)))
            quality = float(0.7 * spare + 0.3 * align)
            out.append(Grasp((x, y, gz), tuple(float(v) for v in top_down_quat(yaw)), float(width),
                             (0.0, 0.0, -1.0), quality, "top", est.name))
        out.sort(key=lambda g: -g.quality)
        return out
