"""``tap``: touch the top of a detected object with the closed fingertips, and lift off again.

An example plugin of a motion skill that touches something on purpose. The safety monitor latches
an e-stop when a robot link touches anything but the motion's contact targets; :meth:`Tap.contact_targets`
names the object to be tapped (a skill without the method may touch only the objects named by the
grasps and estimates it reads). It also reacts to a sensor while a phase runs
(a step hook on the wrist force, stopping the arm within two physics steps) and goes on to its
next phase. See docs/plugins.md.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from py_trees.common import Status
from pydantic import Field

from bt_manip import NodeSpec
from bt_manip.grasping.gripper import FINGERTIP_BEYOND_TCP_M
from bt_manip.plant.geometry import top_down_quat
from bt_manip.skills.motion import MotionSkill
from bt_manip.spec.base import BBReadOf


class TouchWatch:
    """Step hook: stops the arm at the second physics step in a row whose upward force on the hand
    (the wrist sensor's raw reading, tared) rose more than ``threshold_n`` above its value when the
    hook was installed, and keeps the TCP height of that step."""

    def __init__(self, plant, threshold_n: float):
        self.threshold_n = threshold_n
        self.base = self._up(plant)
        self.over = 0
        self.touch_z: float | None = None

    @staticmethod
    def _up(plant) -> float:
        w = plant.wrist
        return float(-(w.raw[2] - w.tare[2]))  # the force on the hand is minus the sensor's reading

    def __call__(self, plant) -> None:
        if self.touch_z is not None:
            return
        self.over = self.over + 1 if self._up(plant) - self.base > self.threshold_n else 0
        if self.over >= 2:
            self.touch_z = float(plant.arm.tcp_pose()[0][2])
            plant.arm.cancel()  # stop where the command is now


class TapSpec(NodeSpec):
    """Lower the closed fingertips onto the top of ``object`` until the wrist feels it, then rise."""

    object: BBReadOf("ObjectEstimate") = Field(..., description="Blackboard key of the ObjectEstimate to tap.")
    contact_force_n: float = Field(3.0, gt=0.5, le=15.0, description="Rise of the wrist force that counts as "
                                   "the touch (N).")
    speed_mps: float = Field(0.02, gt=0, le=0.05, description="Speed of the last 3 cm down (m/s).")
    rise_m: float = Field(0.05, ge=0.01, le=0.2, description="Height above the top to start from and return to (m).")


class Tap(MotionSkill):
    """Above the object's top, down slowly until the wrist force rises by ``contact_force_n``, up again.

    SUCCESS when the touch was felt and the hand is back at ``rise_m`` above the top (the height of
    the touch in the feedback); FAILURE with ``NO_CONTACT`` when the fingertips reach 1 cm below
    the estimated top without feeling anything, ``IK_UNREACHABLE`` when a pose is out of reach,
    ``TRACKING`` when the arm cannot follow; RUNNING while moving.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NO_CONTACT", "IK_UNREACHABLE", "TRACKING")

    def contact_targets(self) -> set[str]:
        """The objects this motion may touch without an e-stop: the one it taps."""
        return {self.read("object").name}

    def plan(self) -> None:
        est = self.read("object")
        arm = self.plant.arm
        orn = top_down_quat(0.0)
        x, y = est.position_m[0], est.position_m[1]
        top = est.top_z_m + FINGERTIP_BEYOND_TCP_M  # TCP heights that put the fingertips at the top
        above = np.array([x, y, top + self.spec.rise_m])
        near = np.array([x, y, top + 0.03])
        below = np.array([x, y, top - 0.01])
        for label, p_ in (("above the top", above), ("1 cm into the top", below)):
            if not self.check_reachable(label, p_, orn):
                return
        arm.set_gripper(0.0, 10.0)  # closed fingertips: they close on the way to above the top
        self.phases = [("above the top", above, orn, 0.2), ("near the top", near, orn, 0.05),
                       ("down to touch", below, orn, self.spec.speed_mps), ("up", above, orn, 0.05)]
        self.touch_z: float | None = None
        self.watch: TouchWatch | None = None

    def on_phase_done(self, label: str):
        if label == "near the top":
            # From here on, a step hook watches the wrist at every physics step (240 Hz), not only
            # at ticks (30 Hz): at 2 cm/s a tick is 0.7 mm of travel into the object.
            self.watch = TouchWatch(self.plant, self.spec.contact_force_n)
            self.plant.step_hooks.append(self.watch)
        if label == "down to touch":  # the descent ended: stopped by the hook, or at its goal
            self._unhook()
            if self.watch is not None and self.watch.touch_z is not None:
                self.touch_z = self.watch.touch_z - FINGERTIP_BEYOND_TCP_M
                return None  # on to "up"
            return self.fail("NO_CONTACT", f"the fingertips went 1 cm below the estimated top "
                             f"({self.read('object').top_z_m:.3f} m) without feeling it")
        return None

    def _unhook(self) -> None:
        w = getattr(self, "watch", None)
        if w is not None and w in self.plant.step_hooks:
            self.plant.step_hooks.remove(w)

    def cancel(self) -> None:
        self._unhook()
        super().cancel()

    def on_finished(self) -> Status:
        est = self.read("object")
        self.feedback_message = (f"tapped {est.name} at z {self.touch_z:.4f} m (fingertips) "
                                 f"({(self.touch_z - est.top_z_m) * 1000:+.1f} mm from its estimated top)")
        return Status.SUCCESS


def register(registry) -> None:
    """Add ``tap`` (a motion node: the builder wraps it in a Safety decorator)."""
    registry.register("tap", TapSpec, Tap, motion=True)
