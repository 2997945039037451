"""``close_gripper``: close the fingers with a force limit, confirm a grasp by contact, watch for slip.

The fingers close at CONTACT_FORCE_N until both touch the object, and only then squeeze with the
skill's ``max_force_n``: a finger that lands first does not push the object with the full force.
When the object does not give way to that (heavy, or jammed) and the other finger stays short of
it, the hand moves toward the touching finger's side at CENTRE_SPEED_MPS (at most CENTRE_MAX_M)
until both touch.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pybullet as p
from py_trees.common import Status
from pydantic import Field

from ..plant.panda import FINGER_JOINTS
from ..spec.base import NodeSpec
from .base import Skill

#: Finger force (N) while closing, until both fingers touch the object. A finger that lands first
#: (the hand a millimetre off the object's centre) pushes the object alone, with both motors through
#: the fingers' coupling: at the full grip force a heavy box that cannot slide is jammed against the
#: table and tips onto the finger, and the wrist reads 46-55 N (measured: a 40 N grip on a 0.5-3 kg
#: box, whatever its mass) -- over the 50 N force limit before anything is held. At 3 N the same
#: picks peak at 6-18 N (5 and 8 N: 8-16 N). The foam-pad and heavy-box place tests of
#: test_skill_place, whose outcomes turn on a newton or two over many yields, pass at 3 N; at 5, 6,
#: 8 and 10 N one of them failed (an e-stop at 60.2 N against 60, a 2.5 kg box at 76.9 N against 75,
#: a TRACKING instead of a placed cup) -- the margin there is small whatever this value.
CONTACT_FORCE_N = 3.0
#: Speed (m/s) of the hand's centring move, toward the finger that touches, while the fingers close
#: on at the contact force: an object too heavy to be pushed at that force is not pushed at all.
CENTRE_SPEED_MPS = 0.01
#: Longest centring move (m): a hand further off than this squeezes at the full force at once.
CENTRE_MAX_M = 0.01
#: The fingers count as stalled after this long (s) under CLOSING_STILL_MPS.
STALL_S = 0.05
CLOSING_STILL_MPS = 0.002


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

    REASONS: ClassVar[tuple[str, ...]] = ("NO_CONTACT", "SLIPPED", "TIMEOUT")

    def start(self) -> None:
        force = min(self.spec.max_force_n, self.ctx.safety.max_grip_force_n)
        self.force_n = force
        # Close at the contact force first; the full force once both fingers touch the object.
        self.squeezing = force <= CONTACT_FORCE_N
        self.centring = None  # the hand's centring move, while one finger touches
        self.plant.arm.set_gripper(0.0, min(force, CONTACT_FORCE_N))
        self.t0 = self.active_now()
        self.last_width = self.plant.arm.gripper_width()
        self.still_s = 0.0
        self.t_last = self.now()
        self.held: int | None = None  # body gripped, once the fingers settle on it
        self.hold_width = 0.0
        self.hold_t0 = 0.0
        self.touched: int | None = None  # body both fingers touched at some point while closing
        # The opening while both fingers last touched it, and the widest while they did: an object
        # squeezed out is between both fingers as they close on after it; one that slides out (under
        # its weight, in a grip too light for it) leaves them at the opening they touched it at.
        self.touched_width = self.touched_widest = 0.0

    def poll(self) -> Status:
        arm = self.plant.arm
        width = arm.gripper_width()
        now = self.now()
        dt = max(now - self.t_last, 1e-9)
        speed = abs(width - self.last_width) / dt
        self.last_width, self.t_last = width, now
        body = self.plant.grasped_body()
        if self.held is None:
            self.still_s = self.still_s + dt if speed < CLOSING_STILL_MPS else 0.0
        if not self.squeezing:
            self._contact_stage(body)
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
        if body is not None:
            if body != self.touched:
                self.touched, self.touched_widest = body, width
            self.touched_width, self.touched_widest = width, max(self.touched_widest, width)
        if width <= self.spec.min_width_m:
            if self.touched is not None:
                name = self.plant.body_name(self.touched)
                closed_on = self.touched_widest - self.touched_width
                if closed_on > self.spec.slip_width_m:
                    return self.fail("SLIPPED", f"{name} was squeezed out from between the fingers: they closed on "
                                     f"by {closed_on * 1000:.1f} mm while both touched it ({self.touched_widest * 1000:.1f} "
                                     f"-> {self.touched_width * 1000:.1f} mm), then to {width * 1000:.1f} mm")
                return self.fail("SLIPPED", f"{name} slid out of the fingers before the grip settled: it left them at "
                                 f"{self.touched_width * 1000:.1f} mm (closed on by {closed_on * 1000:.1f} mm while "
                                 f"both touched it), then they closed to {width * 1000:.1f} mm")
            return self.fail("NO_CONTACT", f"closed to {width * 1000:.1f} mm without holding an object")
        if not self.squeezing:
            if self.active_now() - self.t0 > self.spec.timeout_s:
                return self.fail("TIMEOUT", f"still closing after {self.spec.timeout_s:.1f} s (width {width * 1000:.1f} mm)")
            return Status.RUNNING
        if self.still_s >= 0.1:
            if body is not None:
                self.held, self.hold_width, self.hold_t0 = body, width, now
                self.feedback_message = (f"holding {self.plant.body_name(body)} [grip {grip:.1f}/{self.force_n:.1f} N, "
                                         f"width {width:.4f} m]")
                return Status.SUCCESS if self.spec.hold_s <= 0 else Status.RUNNING
            left, right = self.plant.finger_contacts()
            on = [", ".join(sorted(self.plant.body_name(b) for b in side)) or "nothing" for side in (left, right)]
            return self.fail("NO_CONTACT", f"fingers stalled at {width * 1000:.1f} mm without one object between "
                             f"both (left finger on {on[0]}, right finger on {on[1]})")
        if self.active_now() - self.t0 > self.spec.timeout_s:
            return self.fail("TIMEOUT", f"still closing after {self.spec.timeout_s:.1f} s (width {width * 1000:.1f} mm)")
        return Status.RUNNING

    def _contact_stage(self, body) -> None:
        """Closing at the contact force: squeeze once both fingers touch the same object; while one
        finger alone touches and the fingers have stalled (the object does not give way), move the
        hand toward that finger's side, so that the other finger closes on the object; when there is
        nothing to centre on, or the centring move ends without a grasp, close at the full force."""
        arm = self.plant.arm
        if body is not None:
            self._squeeze()
            return
        stalled = self.still_s >= STALL_S
        if self.centring is not None:
            if self.centring.state != "running":
                self._squeeze()
            return
        if not stalled:
            return
        left, right = self.plant.finger_contacts()
        if bool(left) == bool(right):  # both touch something, or neither: nothing to centre on
            self._squeeze()
            return
        c = self.plant.client
        touching = FINGER_JOINTS[0] if left else FINGER_JOINTS[1]
        other = FINGER_JOINTS[1] if left else FINGER_JOINTS[0]
        pa = np.array(p.getLinkState(arm.body, touching, physicsClientId=c)[0])
        pb = np.array(p.getLinkState(arm.body, other, physicsClientId=c)[0])
        axis = pa - pb
        n = float(np.linalg.norm(axis))
        if n < 1e-6:
            self._squeeze()
            return
        # The other finger is at most the opening away from the object: half of it centres the hand.
        goal = arm.cmd_pos + axis / n * min(0.5 * arm.gripper_width(), CENTRE_MAX_M)
        self.centring = arm.move_to(goal, arm.cmd_orn, CENTRE_SPEED_MPS)

    def _squeeze(self) -> None:
        arm = self.plant.arm
        if self.centring is not None and self.centring.state == "running":
            arm.cancel()
        self.squeezing = True
        self.still_s = 0.0
        arm.set_gripper(0.0, self.force_n)

    def cancel(self) -> None:
        if self.plant is not None and getattr(self, "centring", None) is not None and self.centring.state == "running":
            self.plant.arm.cancel()
