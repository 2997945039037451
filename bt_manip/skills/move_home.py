"""``move_home``: back to the ready pose (gripper down, in front of the base), out of the camera's way."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field

from ..plant.panda import Q_HOME
from ..spec.base import NodeSpec
from .motion import MotionSkill


class MoveHomeSpec(NodeSpec):
    """Go to the home pose: a straight TCP line under the speed limit, then the home joint angles."""

    speed_mps: float = Field(0.25, gt=0, le=1.0, description="TCP speed (m/s).")
    timeout_s: float = Field(10.0, gt=0, le=60.0, description="Time allowed for the final joint move (s).")


class MoveHome(MotionSkill):
    """Cartesian line to the home TCP pose, then a slow joint move to the home configuration.

    SUCCESS when the arm is at the home joint angles (within 0.01 rad); FAILURE with ``TRACKING``
    when the arm cannot follow, ``TIMEOUT`` when the joint move does not settle; RUNNING while moving.
    """

    def plan(self) -> None:
        pos, orn = self.plant.arm.kin.fk(Q_HOME)
        self.phases = [("to home pose", pos, orn, self.spec.speed_mps)]
        self.joint = None

    def on_finished(self) -> Status:
        arm = self.plant.arm
        if self.joint is None:
            if float(np.max(np.abs(arm.q() - np.array(Q_HOME)))) < 0.01:
                return Status.SUCCESS
            self.joint = arm.move_joints(Q_HOME, speed_frac=0.1)
            self.t_joint = self.active_now()
        jm = self.joint
        if jm["state"] == "done":
            self.feedback_message = "home [joint error < 0.01 rad]"
            return Status.SUCCESS
        if jm["state"] == "failed":
            return self.fail("TRACKING", "the arm did not settle at the home joint angles")
        if self.active_now() - self.t_joint > self.spec.timeout_s:
            return self.fail("TIMEOUT", f"home joint move not done after {self.spec.timeout_s:.1f} s")
        err = float(np.max(np.abs(arm.q() - np.array(Q_HOME))))
        self.feedback_message = f"to home joints [max error {err:.3f} rad]"
        return Status.RUNNING
