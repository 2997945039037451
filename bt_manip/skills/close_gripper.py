"""``close_gripper``: close the fingers with a force limit, confirm a grasp by contact, watch for slip."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from ..spec.base import NodeSpec
from .base import Skill


class CloseGripperSpec(NodeSpec):
    """Close the gripper, each finger pushing with at most ``max_force_n``."""

    max_force_n: float = Field(20.0, gt=0, description="Finger force limit (N); at most the task's max_grip_force_n "
                               "(40 N unless the task lowers it).")
    timeout_s: float = Field(2.0, gt=0, le=30.0, description="Sim time allowed for closing (s).")
    min_width_m: float = Field(0.002, ge=0, le=0.02, description="Fully closed below this opening (m): nothing held.")
    hold_s: float = Field(0.15, ge=0, le=2.0, description="Time the grip must stay settled before SUCCESS (s).")
    slip_width_m: float = Field(0.002, gt=0, le=0.02, description="Further closing during the hold that counts as slip (m).")

    def cross_check(self, task):
        lim = task.safety.max_grip_force_n
        if self.max_force_n > lim:
            return [("max_force_n", f"{self.max_force_n} N is above the task's safety limit "
                                    f"max_grip_force_n = {lim} N; the largest value allowed is {lim} N")]
        return []


class CloseGripper(Skill):
    """Close with a force limit until the fingers stall on an object, then hold and watch for slip.

    SUCCESS when both fingers touch the same object, have stopped, and the grip stays settled for
    ``hold_s`` (same object, opening within ``slip_width_m``); FAILURE with ``NO_CONTACT`` when the
    fingers close fully (or stall) without both touching an object, ``SLIPPED`` when an object that
    was gripped leaves the fingers or squeezes out (the fingers close on), ``TIMEOUT`` when they are
    still moving after ``timeout_s``; RUNNING while closing and holding.
    """

    def start(self) -> None:
        force = min(self.spec.max_force_n, self.ctx.safety.max_grip_force_n)
        self.force_n = force
        self.plant.arm.set_gripper(0.0, force)
        self.t0 = self.active_now()
        self.last_width = self.plant.arm.gripper_width()
        self.still_s = 0.0
        self.t_last = self.now()
        self.held: int | None = None  # body gripped, once the fingers settle on it
        self.hold_width = 0.0
        self.hold_t0 = 0.0
        self.touched: int | None = None  # body both fingers touched at some point while closing

    def poll(self) -> Status:
        arm = self.plant.arm
        width = arm.gripper_width()
        now = self.now()
        dt = max(now - self.t_last, 1e-9)
        speed = abs(width - self.last_width) / dt
        self.last_width, self.t_last = width, now
        body = self.plant.grasped_body()
        grip = self.plant.grip_force_n()
        if self.held is not None:
            name = self.plant.body_name(self.held)
            if body != self.held:
                return self.fail("SLIPPED", f"{name} left the fingers {now - self.hold_t0:.2f} s after the grip "
                                 f"settled (width {self.hold_width * 1000:.1f} -> {width * 1000:.1f} mm)")
            if self.hold_width - width > self.spec.slip_width_m:
                return self.fail("SLIPPED", f"{name} is squeezing out: the fingers closed on by "
                                 f"{(self.hold_width - width) * 1000:.1f} mm after the grip settled")
            self.feedback_message = (f"holding {name} [grip {grip:.1f}/{self.force_n:.1f} N, width {width:.4f} m, "
                                     f"settled {now - self.hold_t0:.2f}/{self.spec.hold_s:.2f} s]")
            if now - self.hold_t0 >= self.spec.hold_s:
                return Status.SUCCESS
            return Status.RUNNING
        self.feedback_message = f"closing [grip {grip:.1f}/{self.force_n:.1f} N, width {width:.4f} m]"
        self.still_s = self.still_s + dt if speed < 0.002 else 0.0
        if body is not None:
            self.touched = body
        if width <= self.spec.min_width_m:
            if self.touched is not None:
                return self.fail("SLIPPED", f"{self.plant.body_name(self.touched)} was between the fingers and "
                                 f"squeezed out (closed to {width * 1000:.1f} mm)")
            return self.fail("NO_CONTACT", f"closed to {width * 1000:.1f} mm without holding an object")
        if self.still_s >= 0.1:
            if body is not None:
                self.held, self.hold_width, self.hold_t0 = body, width, now
                self.feedback_message = (f"holding {self.plant.body_name(body)} [grip {grip:.1f}/{self.force_n:.1f} N, "
                                         f"width {width:.4f} m]")
                return Status.SUCCESS if self.spec.hold_s <= 0 else Status.RUNNING
            return self.fail("NO_CONTACT", f"fingers stalled at {width * 1000:.1f} mm without an object between them")
        if self.active_now() - self.t0 > self.spec.timeout_s:
            return self.fail("TIMEOUT", f"still closing after {self.spec.timeout_s:.1f} s (width {width * 1000:.1f} mm)")
        return Status.RUNNING
