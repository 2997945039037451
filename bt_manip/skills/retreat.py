"""``retreat``: move the TCP back, opposite to the last approach (straight up by default)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field, field_validator

from ..spec.base import NodeSpec
from .motion import MotionSkill


class RetreatSpec(NodeSpec):
    """Back off by ``distance_m`` along ``direction`` (world frame; default straight up)."""

    distance_m: float = Field(0.10, gt=0, le=0.5, description="Distance to back off (m).")
    direction: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="World direction to move along.")
    speed_mps: float = Field(0.15, gt=0, le=0.5, description="Speed (m/s).")

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, v):
        if sum(c * c for c in v) < 1e-12:
            raise ValueError("direction must not be the zero vector")
        return v


class Retreat(MotionSkill):
    """Back off in a straight line.

    SUCCESS at the end of the line; FAILURE with ``IK_UNREACHABLE`` when the end is out of reach,
    ``TRACKING`` when the arm is blocked; RUNNING while moving.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("IK_UNREACHABLE", "TRACKING")

    def plan(self) -> None:
        d = np.array(self.spec.direction, dtype=float)
        n = float(np.linalg.norm(d))
        arm = self.plant.arm
        goal = arm.cmd_pos + self.spec.distance_m * d / n
        if self.check_reachable("retreat", goal, arm.cmd_orn):
            self.phases = [("retreating", goal, arm.cmd_orn.copy(), self.spec.speed_mps)]
