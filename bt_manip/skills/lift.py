"""``lift``: raise the TCP straight up, checking that a held object stays in the fingers."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from py_trees.common import Status
from pydantic import Field

from ..spec.base import NodeSpec
from .motion import MotionSkill


class LiftSpec(NodeSpec):
    """Lift by ``height_m``."""

    height_m: float = Field(0.15, gt=0, le=0.5, description="Height to rise (m).")
    speed_mps: float = Field(0.10, gt=0, le=0.5, description="Lift speed (m/s).")
    check_grasp: bool = Field(True, description="Fail with SLIPPED if the held object leaves the fingers.")


class Lift(MotionSkill):
    """Straight up by ``height_m``.

    SUCCESS at the top with the object still between the fingers (when ``check_grasp``); FAILURE
    with ``SLIPPED`` when the object leaves the fingers on the way, ``IK_UNREACHABLE`` when the top
    is out of reach, ``TRACKING`` when the arm cannot follow; RUNNING while rising.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("SLIPPED", "IK_UNREACHABLE", "TRACKING")

    def plan(self) -> None:
        arm = self.plant.arm
        pos, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()
        goal = pos + np.array([0.0, 0.0, self.spec.height_m])
        self.held = self.plant.grasped_body() if self.spec.check_grasp else None
        if self.check_reachable("lift top", goal, orn):
            self.phases = [("lifting", goal, orn, self.spec.speed_mps)]

    def check_during(self, label: str):
        if self.held is not None and self.plant.grasped_body() != self.held:
            return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers while lifting")
        return None

    def on_finished(self) -> Status:
        if self.held is not None and self.plant.grasped_body() != self.held:
            return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers while lifting")
        return Status.SUCCESS
