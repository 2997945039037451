"""Leaves used only by the safety tests (loaded as a task plugin: ``plugins: [safety_plugin.py]``)."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec


class HoldForHandoverSpec(NodeSpec):
    """Hold the arm still with the monitor's handover flag set for ``duration_s``."""

    duration_s: float = Field(5.0, gt=0)
    move_m: float = Field(0.0, ge=0, description="Try to move the TCP this far up meanwhile (m).")
    partner: str | None = Field(None, description="The person (a humans: entry) whose hand takes the object; "
                                "none: the scene's handover_partner.")


class HoldForHandover(Skill):
    """Sets ``handover_hold`` like a handover skill does while it waits for the pull.

    SUCCESS after ``duration_s`` (the flag is cleared); never FAILURE on its own; RUNNING meanwhile.
    """

    def start(self) -> None:
        self.t0 = self.now()
        self.plant.safety.set_handover_partner(self.spec.partner)
        self.plant.safety.handover_hold = True
        self.start_pos = self.plant.arm.tcp_pose()[0]
        if self.spec.move_m > 0:
            arm = self.plant.arm
            self.plant.arm.move_to(arm.cmd_pos + np.array([0, 0, self.spec.move_m]), arm.cmd_orn, 0.1)

    def poll(self) -> Status:
        moved = float(np.linalg.norm(self.plant.arm.tcp_pose()[0] - self.start_pos))
        self.feedback_message = f"holding [{self.now() - self.t0:.2f}/{self.spec.duration_s:.2f} s, moved {moved * 1000:.1f} mm]"
        if self.now() - self.t0 >= self.spec.duration_s:
            self.plant.safety.handover_hold = False
            return Status.SUCCESS
        return Status.RUNNING

    def cancel(self) -> None:
        self.plant.safety.handover_hold = False


class HoldStillSpec(NodeSpec):
    """Run forever without moving."""


class HoldStill(Skill):
    """Never finishes on its own: RUNNING (no SUCCESS or FAILURE of its own)."""

    def poll(self) -> Status:
        self.feedback_message = "holding [0 m/s]"
        return Status.RUNNING


class SqueezeSpec(NodeSpec):
    """Command the fingers shut with ``force_n``, ignoring the task's limits, for ``duration_s``."""

    force_n: float = Field(60.0, gt=0)
    duration_s: float = Field(0.6, gt=0)


class Squeeze(Skill):
    """Asks the gripper directly for a force (a plugin that does not check the limit).

    SUCCESS after ``duration_s``, with the largest finger force seen; RUNNING meanwhile.
    """

    def start(self) -> None:
        self.t0 = self.now()
        self.peak = 0.0
        self.plant.arm.set_gripper(0.0, self.spec.force_n)

    def poll(self) -> Status:
        self.peak = max(self.peak, *self.plant.arm.finger_forces())
        self.feedback_message = f"squeezing [finger force {self.peak:.1f} N]"
        return Status.SUCCESS if self.now() - self.t0 >= self.spec.duration_s else Status.RUNNING


class SwingSpec(NodeSpec):
    """Turn one arm joint by ``delta_rad`` in a joint-space move."""

    joint: int = Field(0, ge=0, le=6)
    delta_rad: float = Field(-1.0)
    speed_frac: float = Field(0.3, gt=0, le=1)


class Swing(Skill):
    """A joint move. SUCCESS when it ends; FAILURE with ``TRACKING`` when it fails; RUNNING meanwhile."""

    def start(self) -> None:
        q = self.plant.arm.q()
        q[self.spec.joint] += self.spec.delta_rad
        self.jm = self.plant.arm.move_joints(q, self.spec.speed_frac)

    def poll(self) -> Status:
        if self.jm["state"] == "done":
            return Status.SUCCESS
        if self.jm["state"] == "failed":
            return self.fail("TRACKING", "joint move failed")
        self.feedback_message = f"swinging [{self.jm['t']:.2f}/{self.jm['T']:.2f} s]"
        return Status.RUNNING

    def cancel(self) -> None:
        self.plant.arm.cancel()


def register(registry):
    registry.register("hold_for_handover", HoldForHandoverSpec, HoldForHandover, motion=True)
    registry.register("hold_still", HoldStillSpec, HoldStill, motion=True)
    registry.register("squeeze", SqueezeSpec, Squeeze, motion=True)
    registry.register("swing", SwingSpec, Swing, motion=True)
