"""``close_gripper``: close the fingers with a force limit and confirm a grasp by contact."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from ..spec.base import NodeSpec
from .base import Skill


class CloseGripperSpec(NodeSpec):
    """Close the gripper, each finger pushing with at most ``max_force_n``."""

    max_force_n: float = Field(20.0, gt=0, le=70.0, description="Finger force limit (N); at most the task's max_grip_force_n.")
    timeout_s: float = Field(2.0, gt=0, le=30.0, description="Sim time allowed for closing (s).")
    min_width_m: float = Field(0.002, ge=0, le=0.02, description="Fully closed below this opening (m): nothing held.")

    def cross_check(self, task):
        lim = task.safety.max_grip_force_n
        if self.max_force_n > lim:
            return [("max_force_n", f"{self.max_force_n} N is above the task's safety limit "
                                    f"max_grip_force_n = {lim} N; the largest value allowed is {lim} N")]
        return []


class CloseGripper(Skill):
    """Close with a force limit until the fingers stall on an object.

    SUCCESS when both fingers touch the same object and have stopped moving (grip established);
    FAILURE with ``NO_CONTACT`` when the fingers close fully (or stall) without both touching an
    object, ``TIMEOUT`` when they are still moving after ``timeout_s``; RUNNING while closing.
    """

    def start(self) -> None:
        force = min(self.spec.max_force_n, self.ctx.safety.max_grip_force_n)
        self.force_n = force
        self.plant.arm.set_gripper(0.0, force)
        self.t0 = self.now()
        self.last_width = self.plant.arm.gripper_width()
        self.still_s = 0.0
        self.t_last = self.t0

    def poll(self) -> Status:
        arm = self.plant.arm
        width = arm.gripper_width()
        now = self.now()
        dt = max(now - self.t_last, 1e-9)
        speed = abs(width - self.last_width) / dt
        self.last_width, self.t_last = width, now
        body = self.plant.grasped_body()
        grip = self.plant.grip_force_n()
        self.feedback_message = f"closing [grip {grip:.1f}/{self.force_n:.1f} N, width {width:.4f} m]"
        self.still_s = self.still_s + dt if speed < 0.002 else 0.0
        if width <= self.spec.min_width_m:
            return self.fail("NO_CONTACT", f"closed to {width * 1000:.1f} mm without touching an object")
        if self.still_s >= 0.1:
            if body is not None:
                self.feedback_message = f"holding {self.plant.body_name(body)} [grip {grip:.1f}/{self.force_n:.1f} N, width {width:.4f} m]"
                return Status.SUCCESS
            return self.fail("NO_CONTACT", f"fingers stalled at {width * 1000:.1f} mm without an object between them")
        if now - self.t0 > self.spec.timeout_s:
            return self.fail("TIMEOUT", f"still closing after {self.spec.timeout_s:.1f} s (width {width * 1000:.1f} mm)")
        return Status.RUNNING
