"""``open_gripper``: open the fingers to a width."""

from __future__ import annotations

from typing import ClassVar

from py_trees.common import Status
from pydantic import Field

from ..spec.base import NodeSpec
from .base import Skill


class OpenGripperSpec(NodeSpec):
    """Open the gripper to ``width_m``."""

    width_m: float = Field(0.08, gt=0, le=0.08, description="Opening (m), at most the 80 mm stroke.")
    timeout_s: float = Field(2.0, gt=0, le=30.0, description="Sim time allowed (s).")


class OpenGripper(Skill):
    """Open to ``width_m``.

    SUCCESS when the opening is within 2 mm of ``width_m``; FAILURE with ``TIMEOUT`` when it is not
    after ``timeout_s`` (something blocks the fingers); RUNNING while opening.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("TIMEOUT",)

    def start(self) -> None:
        self.plant.arm.set_gripper(self.spec.width_m, self.ctx.safety.max_grip_force_n)
        self.t0 = self.now()

    def poll(self) -> Status:
        width = self.plant.arm.gripper_width()
        self.feedback_message = f"opening [width {width:.4f}/{self.spec.width_m:.4f} m]"
        if abs(width - self.spec.width_m) <= 0.002:
            return Status.SUCCESS
        if self.now() - self.t0 > self.spec.timeout_s:
            return self.fail("TIMEOUT", f"opening stuck at {width * 1000:.1f} mm")
        return Status.RUNNING
