"""``place``: lower the held object until the wrist feels the surface (or the target height), release."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import Field, model_validator

from ..spec.base import BBReadOf, NodeSpec
from .base import Skill
from .carry import object_bottom, tcp_for_object
from .motion import unreachable_why
from .types import Grasp, PlaceTarget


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


class ContactWatch:
    """Step hook: stops the descent at the second physics step in a row whose upward wrist force
    rose by more than ``threshold_n`` over the baseline; the arm is sent back to where it measures
    it is, so the position controller does not keep pressing towards the lagging command.

    The force is the sensor's reading of each step (tared), not the running median the safety
    monitor uses: that lags two steps, and a stiffly held heavy box was pressed into the table with
    70-100 N before the median showed the touch; the safety layer then yielded and lifted it 4-5 mm
    off again before the release (2.5 and 2.6 kg boxes). Two steps in a row reject a
    single-sample spike.

    Accelerating the load takes a force too: starting the descent at 0.5 m/s^2 lowers the upward
    force by (load + hand) x a, and the servo overshoots the commanded acceleration (measured: the
    TCP at 0.7 m/s^2); the stop at the end of the fast phase still rings when the slow move starts.
    So the baseline is the force measured once the commanded speed has been constant for
    :data:`STEADY_S`, taken again after every change of speed (the start, a protective stop and its
    resume); while the speed changes, and until the new baseline, a rise counts only beyond
    ``threshold_n`` plus twice the inertial force of the commanded acceleration (measured with a
    3 kg box: 2.9 N against 6.0 N; at constant speed within 0.5 N of the baseline)."""

    def __init__(self, plant, threshold_n: float, motion, load_kg: float, backoff_m: float = 0.001):
        self.plant = plant
        self.threshold_n = threshold_n
        self.motion = motion
        self.backoff_m = backoff_m
        self.allowance_n = 2.0 * (max(0.0, load_kg) + HAND_MASS_KG) * motion.accel_mps2
        self.base = self._reading(plant)
        self.armed = False
        self.t_armed: float | None = None
        self._v = motion.v
        self._steady_since: float | None = None
        self.t_contact: float | None = None
        self.rise_n = 0.0
        self.peak_n = 0.0
        self.over = 0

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
                self.over = 0
            self._v = v
        rise = float(self._reading(plant)[2] - self.base[2])
        self.rise_n = rise
        if self.t_contact is not None:
            self.peak_n = max(self.peak_n, rise)
            return
        limit = self.threshold_n if self.armed else self.threshold_n + self.allowance_n
        self.over = self.over + 1 if rise > limit else 0
        if self.over >= 2:  # two physics steps in a row: not a single-sample spike
            self.t_contact = plant.sim_time
            self.peak_n = rise
            arm = plant.arm
            pos, _ = arm.tcp_pose()
            # Restart the command from the measured pose: the lagging command below it would keep
            # pressing until a move from there had climbed back.
            arm.cmd_pos = pos.copy()
            arm.move_to(pos + np.array([0.0, 0.0, self.backoff_m]), arm.cmd_orn.copy(), 0.02)


class Place(Skill):
    """Down fast to 1 cm above the expected surface, then slowly until contact, then release.

    Contact is felt through the wrist force/torque sensor (checked at every physics step): at the
    first rise of the upward force by ``contact_force_n`` the descent stops where the hand is. If
    the object's bottom gets ``max_below_m`` below the expected surface without contact, it is
    released there. SUCCESS when the gripper is open and no longer touches the object; FAILURE with
    ``SLIPPED`` when the object leaves the fingers before it is down, ``IK_UNREACHABLE`` when the
    lowest pose is out of reach, ``TRACKING`` when the arm cannot follow, ``TIMEOUT`` after
    ``timeout_s``; RUNNING while lowering and releasing.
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
        self.state = "refuse" if self.held is None else "fast"
        ok, _ = arm.reachable(self.lowest, orn)
        if self.state != "refuse" and not ok:
            self.state = "unreachable"
            self.why = unreachable_why(arm, self.lowest, orn)
            return
        if self.state == "fast":
            self.motion = arm.move_to(self.above, orn, self.spec.approach_speed_mps)
        self.t_state = self.now()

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

    def poll(self) -> Status:
        arm = self.plant.arm
        if self.state == "refuse":
            return self.fail("SLIPPED", "nothing is held between the fingers")
        if self.state == "unreachable":
            return self.fail("IK_UNREACHABLE", f"lowest place pose {np.round(self.lowest, 3).tolist()} is out of "
                             f"reach ({self.why})")
        if self.active_now() - self.t0 > self.spec.timeout_s:
            self.cancel()
            return self.fail("TIMEOUT", f"place not done after {self.spec.timeout_s:.1f} s (state {self.state})")
        w = self.watch
        if self.state in ("fast", "slow"):
            if self.plant.grasped_body() != self.held:
                self.cancel()
                return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers before it was down")
            if w is not None and w.t_contact is not None:
                self.state = "settle"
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
                    self.motion = arm.move_to(self.lowest, self.orn, self.spec.contact_speed_mps)
                    load_kg = max(0.0, -float(self.plant.wrist.external[2])) / self.plant.spec.physics.gravity_mps2
                    self.watch = w = ContactWatch(self.plant, self.spec.contact_force_n, self.motion, load_kg)
                    self.plant.step_hooks.append(w)
                else:
                    self._release(f"target height reached without contact (force rise {w.rise_n:.1f} N)")
        if self.state == "settle" and self.now() - self.t_state >= 0.1:
            self._release(f"contact at t={w.t_contact:.2f} s, {self.surface_gap() * 1000:+.1f} mm from the expected "
                          f"surface, peak rise {w.peak_n:.1f} N (unfiltered, per step)")
        if self.state == "release":
            width = arm.gripper_width()
            left, right = self.plant.finger_contacts()
            touching = self.held in left or self.held in right
            self.feedback_message = f"releasing [width {width:.4f}/{self.spec.open_width_m:.3f} m; {self.release_why}]"
            if not touching and width >= self.spec.open_width_m - 0.01:
                self._unhook()
                self.feedback_message = f"placed [{self.release_why}]"
                return Status.SUCCESS
            if self.now() - self.t_state > 2.0:
                self.cancel()
                return self.fail("TIMEOUT", f"the fingers still touch the object after opening ({width * 1000:.1f} mm)")
            return Status.RUNNING
        bottom = object_bottom(*arm.tcp_pose(), self.grasp)
        rise = w.rise_n if w is not None else 0.0
        self.feedback_message = (f"lowering [{self.state}: bottom {bottom[2] - self.surface:+.4f} m from the surface, "
                                 f"force rise {rise:.1f}/{self.spec.contact_force_n:.1f} N]")
        return Status.RUNNING

    def surface_gap(self) -> float:
        bottom = object_bottom(*self.plant.arm.tcp_pose(), self.grasp)
        return float(bottom[2] - self.surface)
