"""``place``: lower the held object until the wrist feels the surface (or the target height), release."""

from __future__ import annotations

import numpy as np
import pybullet as p
from py_trees.common import Status
from pydantic import Field, model_validator

from ..plant.panda import FINGER_JOINTS, FINGER_MAX_M
from ..safety.monitor import TOUCH_DISTANCE_M
from ..spec.base import BBReadOf, NodeSpec
from ..types import Grasp, PlaceTarget
from .base import Skill
from .carry import object_bottom, tcp_for_object
from .motion import unreachable_why


class PlaceSpec(NodeSpec):
    """Lower the object held with ``grasp`` onto a surface and open the gripper."""

    grasp: BBReadOf("Grasp") = Field(..., description="Blackboard key of the grasp the object was taken with.")
    target: BBReadOf("PlaceTarget") | None = Field(None, description="Blackboard key of a PlaceTarget (its surface height); "
                                  "default: the surface the object was picked from.")
    surface_z_m: float | None = Field(None, gt=0, le=2.0, description="Surface height (m), instead of a target.")
    approach_speed_mps: float = Field(0.05, gt=0, le=0.2, description="Speed down to 1 cm above the surface (m/s).")
    contact_speed_mps: float = Field(0.01, gt=0, le=0.05, description="Speed of the last centimetre (m/s).")
    contact_force_n: float = Field(2.0, gt=0.3, le=20.0, description="Rise of the upward wrist force that "
                                   "counts as contact (N).")
    max_below_m: float = Field(0.008, ge=0.0, le=0.03, description="How far below the expected surface to go "
                               "at most before releasing anyway (m).")
    open_width_m: float = Field(0.08, gt=0, le=0.08, description="Opening to release with (m).")
    soft_grip: bool = Field(True, description="For the last centimetre, loosen the grip to what the measured "
                            "weight needs, so the object can slide up in the fingers instead of pressing hard.")
    friction: float = Field(0.5, gt=0.05, le=2.0, description="Finger friction assumed for the soft grip.")
    timeout_s: float = Field(15.0, gt=0, le=60.0, description="Time allowed (s, excluding protective stops).")

    @model_validator(mode="after")
    def _one_surface(self) -> "PlaceSpec":
        if self.target is not None and self.surface_z_m is not None:
            raise ValueError("give at most one of 'target' or 'surface_z_m'")
        return self


#: Mass (kg) below the wrist sensor: panda_hand 0.81 kg and two 0.1 kg fingers (panda.urdf).
HAND_MASS_KG = 1.01
#: Time (s) the commanded speed must stay constant before the contact baseline is taken: the
#: servo's transient after a speed change (measured: the wrist force settles within 0.04 s).
STEADY_S = 0.05
#: A finger contact point with more normal force than this (N) is touching, whatever its distance.
#: pybullet reports points within the contact margin at a positive distance too, pressing on nothing
#: (measured on fully open fingers beside a 76 mm box: pads 0.83 and 0.92 mm away, 0.0 N); a point
#: counts as touching, as for the safety monitor, only within TOUCH_DISTANCE_M (0.5 mm) or with a force.
TOUCH_FORCE_N = 0.01
#: The gripper's full opening (m).
STROKE_M = 2 * FINGER_MAX_M
#: How long (s) the touch must hold, in the wrist's median-filtered signal (the one the safety
#: monitor reads) and with the arm not yielding to a force, before the object is let go; a touch
#: lost for as long (the arm yielded and lifted it, or a single-step spike stopped the descent in
#: the air) lowers it again.
CONFIRM_S = 0.1
#: The filtered rise (as a fraction of ``contact_force_n``) that counts as still touching. Below the
#: stop threshold, so that a surface that gives (a foam pad) and was felt just past the threshold
#: still counts: the touch is judged with a margin, not at the level that stopped the descent.
HOLD_FRACTION = 0.5


def finger_touch(plant, body: int) -> tuple[float, float] | None:
    """(nearest distance m, total normal force N) of the finger points that touch ``body`` (within
    :data:`TOUCH_DISTANCE_M`, or pressing with more than :data:`TOUCH_FORCE_N`); None when none does."""
    pts = [pt for link in FINGER_JOINTS for pt in p.getContactPoints(
        bodyA=plant.robot, bodyB=body, linkIndexA=link, physicsClientId=plant.client)]
    touch = [pt for pt in pts if pt[8] <= TOUCH_DISTANCE_M or pt[9] > TOUCH_FORCE_N]
    if not touch:
        return None
    return min(float(pt[8]) for pt in touch), sum(float(pt[9]) for pt in touch)


class ContactWatch:
    """Step hook: stops the descent at the first physics step whose upward wrist force rose by
    more than ``threshold_n`` over the baseline, holding the arm where it measures it is; from then
    on it tracks whether the touch holds (:attr:`touch_s`, :attr:`lost_s`).

    The stop reads the sensor's value of each step (tared), not the running median the safety
    monitor uses: the arm's position servo keeps the commanded speed against a rigid surface, so
    the force rises within one step to what the grip's friction bears (~110 N with a 3 kg box held
    at 40 N), and every step it goes on pressing shows in the monitor's median of five. Stopping at
    the first step leaves two or three such steps, which the median rejects (measured over eleven
    contact phases with 3 kg: filtered peak 2-37 N against the 50 N force limit, most of it the
    hold's static press); waiting for a second step left four, and at most phases the median
    crossed the limit: the arm yielded off the table (61-73 N with 2.5 kg) or latched an e-stop
    (78-80 N). A step over the threshold that is a spike, not a touch, only pauses the descent:
    the release waits for the filtered signal.

    The arm holds at the measured pose, not above it: a hold above the contact point lifts the
    object off the surface again before the release.

    Accelerating the load takes a force too: starting the descent at 0.5 m/s^2 lowers the upward
    force by (load + hand) x a, and the servo overshoots the commanded acceleration (measured: the
    TCP at 0.7 m/s^2); the stop at the end of the fast phase still rings when the slow move starts.
    So the baseline is the force measured once the commanded speed has been constant for
    :data:`STEADY_S`, taken again after every change of speed (the start, a protective stop and its
    resume); while the speed changes, and until the new baseline, a rise counts only beyond
    ``threshold_n`` plus twice the inertial force of the commanded acceleration (measured with a
    3 kg box: 2.9 N against 6.0 N; at constant speed within 0.5 N of the baseline).

    After the stop, :attr:`touch_s` is how long the median-filtered rise has stayed at or above
    ``HOLD_FRACTION x threshold_n`` with the arm not yielding to a force, and :attr:`lost_s` how
    long it has stayed below (not yielding either); both count whole physics steps."""

    def __init__(self, plant, threshold_n: float, motion, load_kg: float):
        self.plant = plant
        self.threshold_n = threshold_n
        self.hold_n = HOLD_FRACTION * threshold_n
        self.motion = motion
        self.allowance_n = 2.0 * (max(0.0, load_kg) + HAND_MASS_KG) * motion.accel_mps2
        self.base = self._reading(plant)
        self.armed = False
        self.t_armed: float | None = None
        self._v = motion.v
        self._steady_since: float | None = None
        self.t_contact: float | None = None
        self.rise_n = 0.0
        self.peak_n = 0.0
        self.touch_s = 0.0
        self.lost_s = 0.0
        self.filtered_rise_n = 0.0

    @staticmethod
    def _reading(plant) -> np.ndarray:
        w = plant.wrist
        return -(w.raw[:3] - w.tare[:3])

    def __call__(self, plant) -> None:
        if self.t_contact is None:
            v = self.motion.v
            if abs(v - self._v) > 1e-9:
                self._steady_since = None
                self.armed = False
            elif self._steady_since is None:
                self._steady_since = plant.sim_time
            elif not self.armed and plant.sim_time - self._steady_since >= STEADY_S - 1e-9:
                self.base = self._reading(plant)
                self.armed = True
                self.t_armed = plant.sim_time
            self._v = v
        rise = float(self._reading(plant)[2] - self.base[2])
        self.rise_n = rise
        if self.t_contact is not None:
            self.peak_n = max(self.peak_n, rise)
            self.filtered_rise_n = f = float(plant.wrist.external[2] - self.base[2])
            if plant.arm.impedance.active:  # yielding to a force: neither a touch nor its loss
                self.touch_s = self.lost_s = 0.0
            elif f >= self.hold_n:
                self.touch_s += plant.dt
                self.lost_s = 0.0
            else:
                self.lost_s += plant.dt
                self.touch_s = 0.0
            return
        limit = self.threshold_n if self.armed else self.threshold_n + self.allowance_n
        if rise > limit:
            self.t_contact = plant.sim_time
            self.peak_n = rise
            arm = plant.arm
            pos, _ = arm.tcp_pose()
            # Hold from the measured pose: the lagging command below it would keep pressing until
            # a move from there had arrived.
            arm.cmd_pos = pos.copy()
            arm.move_to(pos, arm.cmd_orn.copy(), 0.02)


class Place(Skill):
    """Down fast to 1 cm above the expected surface, then slowly until contact, then release.

    Contact is felt through the wrist force/torque sensor (checked at every physics step): at the
    first rise of the upward force by ``contact_force_n`` the descent stops where the hand is. The
    object is let go once the touch has held for 0.1 s in the wrist's filtered signal (a rise of at
    least half ``contact_force_n``, the arm not yielding to a force); a touch lost for as long
    lowers it again. If the object's bottom gets ``max_below_m`` below the expected surface
    without contact, it is released there. SUCCESS when the gripper is open and no finger touches
    the object any more (as for the safety monitor: no finger point within 0.5 mm of it or pressing
    on it); FAILURE with
    ``SLIPPED`` when nothing is held or the object leaves the fingers before it is down,
    ``NO_PLACE`` when opening to ``open_width_m`` (narrower than the full stroke) would leave the
    pads on the held object (refused before moving: an opening narrower than the object squeezes
    it instead), ``IK_UNREACHABLE`` when the lowest pose is out of reach,
    ``TRACKING`` when the arm cannot follow, ``TIMEOUT`` after ``timeout_s`` or when the fingers
    still touch the object 2 s into the release; RUNNING while lowering and releasing.
    """

    def start(self) -> None:
        g: Grasp = self.read("grasp")
        self.grasp = g
        arm = self.plant.arm
        if self.spec.target is not None:
            t: PlaceTarget = self.read("target")
            surface = float(t.position_m[2])
        elif self.spec.surface_z_m is not None:
            surface = self.spec.surface_z_m
        else:
            surface = float(g.meta.get("support_z_m", self.plant.table_top_z))
        self.surface = surface
        pos, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()
        bottom = object_bottom(pos, orn, g)
        self.above, _ = tcp_for_object([bottom[0], bottom[1], surface + 0.01], orn, g)
        self.lowest, _ = tcp_for_object([bottom[0], bottom[1], surface - self.spec.max_below_m], orn, g)
        self.orn = orn
        self.t0 = self.active_now()
        self.held = self.plant.grasped_body()
        self.watch: ContactWatch | None = None
        self.touches = 0
        self.state = "refuse" if self.held is None else "fast"
        if self.state == "fast":
            self.held_width = arm.gripper_width()
            self.open_needed_m = self.held_width + 2.0 * (TOUCH_DISTANCE_M - self._deepest_pad())
            if self.spec.open_width_m <= self.open_needed_m and self.spec.open_width_m < STROKE_M - 1e-9:
                # Opening to this would keep the pads on the object (one narrower than it squeezes
                # it with the full grip force) and time out. At the full stroke there is no wider
                # opening to ask for: the object is set down and released as far as it goes.
                self.state = "narrow"
                return
        ok, _ = arm.reachable(self.lowest, orn)
        if self.state != "refuse" and not ok:
            self.state = "unreachable"
            self.why = unreachable_why(arm, self.lowest, orn)
            return
        if self.state == "fast":
            self.motion = arm.move_to(self.above, orn, self.spec.approach_speed_mps)
        self.t_state = self.now()

    def _deepest_pad(self) -> float:
        """The held object's distance (m, negative inside) from the finger pad that is deepest in it:
        each pad moves by half of a change of the opening, so the release clears the object when
        half of (open_width_m - the opening now) is more than TOUCH_DISTANCE_M beyond this."""
        pl = self.plant
        per_pad = []
        for link in FINGER_JOINTS:
            pts = p.getContactPoints(bodyA=pl.robot, bodyB=self.held, linkIndexA=link, physicsClientId=pl.client)
            per_pad.append(min((float(pt[8]) for pt in pts), default=0.0))
        return min(per_pad)

    def _unhook(self) -> None:
        if self.watch is not None and self.watch in self.plant.step_hooks:
            self.plant.step_hooks.remove(self.watch)

    def cancel(self) -> None:
        self._unhook()
        if self.plant is not None:
            self.plant.arm.cancel()

    def _soften(self) -> None:
        """Grip just firmly enough for the weight the wrist measures (x1.5, at least 3 N)."""
        weight = max(0.0, -float(self.plant.wrist.external[2]))
        self.grip_n = min(self.ctx.safety.max_grip_force_n, max(3.0, 1.5 * weight / (2 * self.spec.friction)))
        arm = self.plant.arm
        arm.set_gripper(arm.gripper_target_m, min(arm.gripper_force_n, self.grip_n))

    def _release(self, why: str) -> None:
        self.state = "release"
        self.release_why = why
        self.t_state = self.now()
        self.plant.arm.set_gripper(self.spec.open_width_m, self.ctx.safety.max_grip_force_n)

    def _lower(self) -> None:
        """The slow descent to the lowest pose, with a new contact watch (baseline at its speed)."""
        arm = self.plant.arm
        self.motion = arm.move_to(self.lowest, self.orn, self.spec.contact_speed_mps)
        load_kg = max(0.0, -float(self.plant.wrist.external[2])) / self.plant.spec.physics.gravity_mps2
        self.watch = ContactWatch(self.plant, self.spec.contact_force_n, self.motion, load_kg)
        self.plant.step_hooks.append(self.watch)
        self.touches += 1

    def poll(self) -> Status:
        arm = self.plant.arm
        if self.state == "refuse":
            return self.fail("SLIPPED", "nothing is held between the fingers")
        if self.state == "narrow":
            need = (f"more than {self.open_needed_m * 1000:.1f} mm would" if self.open_needed_m < STROKE_M else
                    f"it takes more than {self.open_needed_m * 1000:.1f} mm, beyond the {STROKE_M * 1000:.0f} mm stroke")
            return self.fail("NO_PLACE", f"the fingers are at {self.held_width * 1000:.1f} mm on "
                             f"{self.plant.body_name(self.held)}; open_width_m {self.spec.open_width_m * 1000:.1f} mm "
                             f"would not open them off it ({need})")
        if self.state == "unreachable":
            return self.fail("IK_UNREACHABLE", f"lowest place pose {np.round(self.lowest, 3).tolist()} is out of "
                             f"reach ({self.why})")
        if self.active_now() - self.t0 > self.spec.timeout_s:
            self.cancel()
            return self.fail("TIMEOUT", f"place not done after {self.spec.timeout_s:.1f} s (state {self.state})")
        w = self.watch
        if self.state in ("fast", "slow", "touch"):
            if self.plant.grasped_body() != self.held:
                self.cancel()
                return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers before it was down")
        if self.state in ("fast", "slow"):
            if w is not None and w.t_contact is not None:
                self.state = "touch"
                self.t_state = self.now()
            elif self.motion.state == "failed":
                self.cancel()
                return self.fail("TRACKING", f"lowering: TCP did not follow (error {self.motion.final_error_m * 1000:.1f} mm)")
            elif self.motion.state == "done":
                if self.state == "fast":
                    # Contact is watched from here on, against the force while moving slowly.
                    self.state = "slow"
                    if self.spec.soft_grip:
                        self._soften()
                    self._lower()
                else:
                    self._release(f"target height reached without contact (force rise {w.rise_n:.1f} N)")
        if self.state == "touch":
            if w.touch_s >= CONFIRM_S - 1e-9:
                self._release(f"contact at t={w.t_contact:.2f} s, {self.surface_gap() * 1000:+.1f} mm from the expected "
                              f"surface, peak rise {w.peak_n:.1f} N (unfiltered, per step); touch held "
                              f"{w.filtered_rise_n:.1f} N (filtered) for {CONFIRM_S:.2f} s"
                              + (f", after {self.touches} descents" if self.touches > 1 else ""))
            elif w.lost_s >= CONFIRM_S - 1e-9:
                # Stopped in the air (a spike), or the arm yielded and lifted the object off:
                # lower it again from where the arm is.
                self._unhook()
                self.state = "slow"
                self._lower()
        if self.state == "release":
            width = arm.gripper_width()
            touch = finger_touch(self.plant, self.held)
            self.feedback_message = f"releasing [width {width:.4f}/{self.spec.open_width_m:.3f} m; {self.release_why}]"
            if touch is None and width >= self.spec.open_width_m - 0.01:
                self._unhook()
                self.feedback_message = f"placed [{self.release_why}]"
                return Status.SUCCESS
            if self.now() - self.t_state > 2.0:
                self.cancel()
                if touch is None:
                    return self.fail("TIMEOUT", f"the fingers did not open: {width * 1000:.1f} mm of "
                                     f"{self.spec.open_width_m * 1000:.1f} mm after 2 s")
                return self.fail("TIMEOUT", f"the fingers still touch the object after opening ({width * 1000:.1f} mm; "
                                 f"nearest finger point {touch[0] * 1000:+.2f} mm from it, {touch[1]:.1f} N)")
            return Status.RUNNING
        bottom = object_bottom(*arm.tcp_pose(), self.grasp)
        rise = w.rise_n if w is not None else 0.0
        self.feedback_message = (f"lowering [{self.state}: bottom {bottom[2] - self.surface:+.4f} m from the surface, "
                                 f"force rise {rise:.1f}/{self.spec.contact_force_n:.1f} N]")
        return Status.RUNNING

    def surface_gap(self) -> float:
        bottom = object_bottom(*self.plant.arm.tcp_pose(), self.grasp)
        return float(bottom[2] - self.surface)
