"""``ground_truth_box``: the bench's ablation of perception (not a skill for tasks).

It writes, in place of ``detect_object``'s estimate, the object's true bounding box turned by its
yaw (read from the simulator, which no skill may do) as a ``box`` ObjectEstimate, so that the same
planner, approach and grip can be measured with perfect perception beside the camera's. Loaded by
``bench/bench_objects.py`` through a task's ``plugins:`` list.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
from py_trees.common import Status
from pydantic import Field

from bt_manip import NodeSpec
from bt_manip.plant.geometry import yaw_of
from bt_manip.skills.base import Skill
from bt_manip.spec.base import BBWriteOf
from bt_manip.types import ObjectEstimate


class GroundTruthBoxSpec(NodeSpec):
    """Write the true bounding box of ``target`` as an ObjectEstimate (bench ablation only)."""

    target: str = Field(..., description="Name of the object.")
    output: BBWriteOf("ObjectEstimate") = Field(..., description="Blackboard key that receives the estimate.")


class GroundTruthBox(Skill):
    """SUCCESS at once, with the object's true bounding box in its yawed frame as a box estimate.

    The box is the axis-aligned box of the object turned back by its yaw (the object is turned
    for the measurement and put back exactly where it was, at rest)."""

    def poll(self) -> Status:
        pl = self.plant
        c = pl.client
        o = pl.objects[self.spec.target]
        pos, orn = p.getBasePositionAndOrientation(o.body, physicsClientId=c)
        yaw = yaw_of(np.array(orn))
        back = p.multiplyTransforms([0, 0, 0], p.getQuaternionFromEuler([0, 0, -yaw]), pos, orn)[1]
        v, w = p.getBaseVelocity(o.body, physicsClientId=c)
        p.resetBasePositionAndOrientation(o.body, pos, back, physicsClientId=c)
        links = range(-1, p.getNumJoints(o.body, physicsClientId=c))
        boxes = [p.getAABB(o.body, j, physicsClientId=c) for j in links]
        p.resetBasePositionAndOrientation(o.body, pos, orn, physicsClientId=c)
        p.resetBaseVelocity(o.body, v, w, physicsClientId=c)
        lo = np.array([min(b[0][k] for b in boxes) + 0.001 for k in range(3)])
        hi = np.array([max(b[1][k] for b in boxes) - 0.001 for k in range(3)])
        # The box's centre, measured in the turned-back pose about the same origin, turned by the yaw.
        mid = (lo + hi) / 2 - np.array(pos)
        cz, sz = math.cos(yaw), math.sin(yaw)
        cx, cy = pos[0] + cz * mid[0] - sz * mid[1], pos[1] + sz * mid[0] + cz * mid[1]
        s = pl.table_top_z
        size = {"x_m": float(hi[0] - lo[0]), "y_m": float(hi[1] - lo[1]), "z_m": float(hi[2] - s)}
        est = ObjectEstimate(self.spec.target, "box", (float(cx), float(cy), float((s + hi[2]) / 2)),
                             float(yaw), size, 0.001, "ground_truth", s, o.category)
        self.write("output", est)
        return Status.SUCCESS


def register(registry):
    registry.register("ground_truth_box", GroundTruthBoxSpec, GroundTruthBox)
