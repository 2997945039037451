"""A leaf used only by the power-and-force-limiting tests (a task plugin): it moves an object's
estimate on the blackboard, as a camera that misjudged where the object is would have."""

from __future__ import annotations

import dataclasses

from py_trees.common import Status
from pydantic import Field

from bt_manip.skills.base import Skill
from bt_manip.spec.base import BBReadOf, BBWriteOf, NodeSpec


class ShiftEstimateSpec(NodeSpec):
    """Write ``object``'s estimate to ``output`` moved by ``offset_m`` (world, m)."""

    object: BBReadOf("ObjectEstimate") = Field(..., description="Blackboard key of the estimate.")
    output: BBWriteOf("ObjectEstimate") = Field(..., description="Blackboard key for the moved estimate.")
    offset_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="Offset (world, m).")


class ShiftEstimate(Skill):
    """SUCCESS at once, with the moved estimate written."""

    def poll(self) -> Status:
        e = self.read("object")
        pos = tuple(float(a + b) for a, b in zip(e.position_m, self.spec.offset_m))
        self.write("output", dataclasses.replace(e, position_m=pos))
        return Status.SUCCESS


def register(registry):
    registry.register("shift_estimate", ShiftEstimateSpec, ShiftEstimate)
