"""``handover``: hand the held object to a person: offer it, wait for their pull, let go, back off."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from py_trees.common import Status
from pydantic import Field, field_validator

from ..spec.base import BBReadOf, NodeSpec, WorldM
from .base import Skill
from ..plant.geometry import quat_to_matrix
from .carry import object_bottom, tcp_for_object, wrap
from .motion import unreachable_why
from .types import Grasp

G = 9.81


class HandoverSpec(NodeSpec):
    """Carry the object held with ``grasp`` to ``position_m``, hold still, release on the person's pull."""

    grasp: BBReadOf("Grasp") = Field(..., description="Blackboard key of the grasp the object was taken with.")
    position_m: tuple[WorldM, WorldM, WorldM] = Field(..., description="Where to offer the object: its bottom "
                                                   "centre (world, m), in front of the person's hand.")
    pull_direction: tuple[float, float, float] = Field(..., description="Direction the person pulls in "
                                                       "(world, towards them); the hand turns to let the object "
                                                       "slide out of the fingers that way.")
    timeout_s: float = Field(20.0, gt=0, le=300.0, description="How long to wait for the pull (s, excluding protective stops).")
    min_pull_n: float = Field(5.0, gt=0, le=50.0, description="Pull threshold floor (N).")
    weight_fraction: float = Field(0.3, gt=0, le=3.0, description="Pull threshold as a fraction of the "
                                   "object's measured weight, if that is higher (the threshold is "
                                   "max(min_pull_n, weight_fraction m g)).")
    hold_s: float = Field(0.05, gt=0, le=1.0, description="The pull must stay above the threshold this long (s).")
    filter_s: float = Field(0.02, ge=0, le=0.5, description="Time constant of the low-pass on the pull signal (s).")
    speed_mps: float = Field(0.25, gt=0, le=1.0, description="Carry speed (m/s).")
    retreat_m: float = Field(0.12, ge=0.0, le=0.4, description="Back-off after release, away from the person (m).")
    object_ahead: bool = Field(True, description="Turn the hand so that the object's body is on the person's side "
                               "of the fingers (either way along the finger pads; the other way when that pose is "
                               "out of reach): their hand meets the object, not the fingers.")

    @field_validator("pull_direction")
    @classmethod
    def _horizontal(cls, v):
        if v[0] * v[0] + v[1] * v[1] < 1e-6:
            raise ValueError("pull_direction must have a horizontal component (the object slides out sideways)")
        return v


class PullDetector:
    """Step hook: the wrist force along the pull, low-passed, above a threshold for ``hold_s``.

    The baseline is the median of the filtered force over the settling window (the object's weight
    is in it). A push (towards the robot) has a negative component and never counts; noise is far
    below the threshold after the median filter and the low-pass.
    """

    def __init__(self, plant, direction: np.ndarray, baseline: np.ndarray, threshold_n: float, hold_s: float,
                 filter_s: float):
        self.direction = direction
        self.baseline = baseline
        self.threshold_n = threshold_n
        self.hold_s = hold_s
        self.alpha = 1.0 if filter_s <= 0 else plant.dt / (filter_s + plant.dt)
        self.value = 0.0
        self.peak = 0.0
        self.above_s = 0.0
        self.t_detect: float | None = None

    def __call__(self, plant) -> None:
        if self.t_detect is not None:
            return
        along = float((plant.wrist.external - self.baseline) @ self.direction)
        self.value += self.alpha * (along - self.value)
        self.peak = max(self.peak, self.value)
        self.above_s = self.above_s + plant.dt if self.value > self.threshold_n else 0.0
        if self.above_s >= self.hold_s - 1e-9:
            self.t_detect = plant.sim_time
            # Let go at once, within the step: the person is already pulling.
            plant.arm.set_gripper(0.08, plant.arm.gripper_force_n)


class Handover(Skill):
    """Offer, wait for the pull, release, retreat.

    The object is carried up and across, upright, to ``position_m`` with the hand turned so that
    its x axis (out of the fingers, along the finger pads) points along ``pull_direction``, or
    against it when that puts the object's body on the person's side (``object_ahead``; a mug held
    by its handle either way round is offered body first). Once
    the arm is still, ``plant.safety.handover_hold`` is set and a baseline of the wrist force is
    taken; the object is released when the low-passed force along the pull exceeds
    max(``min_pull_n``, ``weight_fraction`` m g) for ``hold_s`` (m measured by the wrist). Then
    the hold is cleared and the arm backs off ``retreat_m`` away from the person.

    SUCCESS when the object has left the fingers after a pull and the arm has backed off; FAILURE
    with ``HANDOVER_TIMEOUT`` when nobody pulls within ``timeout_s`` (the object stays in the hand),
    ``SLIPPED`` when it leaves the fingers before the pull, ``IK_UNREACHABLE`` when the handover pose,
    a pose on the way to it or the back-off pose is out of reach (all checked before moving),
    ``TRACKING`` when the arm cannot follow, ``TIMEOUT`` when the fingers still touch the object 3 s
    after letting go; RUNNING while carrying, waiting, releasing and backing off.
    """

    def start(self) -> None:
        g: Grasp = self.read("grasp")
        self.grasp = g
        arm = self.plant.arm
        d = np.array(self.spec.pull_direction, dtype=float)
        self.pull = d / np.linalg.norm(d)
        pos, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()
        # Turn about the vertical so that the hand's x axis points along the horizontal pull.
        # The object slides out along the finger pads, the hand's x axis either way: turn x (or -x,
        # when the object's centre lies behind the TCP along x, as in one of a mug's two handle
        # grasps) toward the person, so that the body of the object is on their side.
        x = quat_to_matrix(orn)[:, 0]
        dyaw = wrap(math.atan2(self.pull[1], self.pull[0]) - math.atan2(x[1], x[0])) if np.hypot(x[0], x[1]) > 0.3 else 0.0
        ahead = float(g.meta.get("object_in_tcp_m", (0.0, 0.0, 0.0))[0])
        turns = [dyaw, wrap(dyaw + math.pi)]
        if self.spec.object_ahead and ahead < -0.005:
            turns.reverse()
        bottom = object_bottom(pos, orn, g)
        target = np.array(self.spec.position_m, dtype=float)
        carry_z = max(bottom[2], target[2]) + 0.03
        up, _ = tcp_for_object([bottom[0], bottom[1], carry_z], orn, g)
        self.held = self.plant.grasped_body()
        self.state = "carry"
        self.detector: PullDetector | None = None
        self.failure: tuple[str, str] | None = None
        if self.held is None:
            self.failure = ("SLIPPED", "nothing is held between the fingers")
            return
        ok, _ = arm.reachable(up, orn)
        if not ok:
            self.failure = ("IK_UNREACHABLE", f"carry height {np.round(up, 3).tolist()} is out of reach "
                            f"({unreachable_why(arm, up, orn)})")
            return
        tries = turns if self.spec.object_ahead and abs(ahead) > 0.005 else turns[:1]
        for k, turn in enumerate(tries):
            across, orn2 = tcp_for_object([target[0], target[1], carry_z], orn, g, turn)
            offer, _ = tcp_for_object(target, orn, g, turn)
            # The back-off after the release: from the handover pose, away from the person and 3 cm up.
            back = offer - self.pull * self.spec.retreat_m + np.array([0.0, 0.0, 0.03])
            missed = None
            for label, p_, o_ in (("above the handover pose", across, orn2), ("handover pose", offer, orn2),
                                  ("back-off pose", back, orn2)):
                if not arm.reachable(p_, o_)[0]:
                    missed = ("IK_UNREACHABLE", f"{label} {np.round(p_, 3).tolist()} is out of reach "
                              f"({unreachable_why(arm, p_, o_)})")
                    break
            if missed is None:
                break
            if k == len(tries) - 1:
                self.failure = missed
                return
        self.offer_orn = orn2
        self.moves = [(up, orn), (across, orn2), (offer, orn2)]
        self.motion = arm.move_to(*self.moves.pop(0), self.spec.speed_mps)
        self.samples: deque = deque(maxlen=30)

    # -- the hold flag and the hook ----------------------------------------------------------
    def _set_hold(self, on: bool) -> None:
        mon = self.plant.safety
        if mon is not None:
            mon.handover_hold = on

    def _unhook(self) -> None:
        if self.detector is not None and self.detector in self.plant.step_hooks:
            self.plant.step_hooks.remove(self.detector)

    def cancel(self) -> None:
        self._unhook()
        self._set_hold(False)
        if self.plant is not None:
            self.plant.arm.cancel()

    def _end_fail(self, reason: str, message: str) -> Status:
        self._unhook()
        self._set_hold(False)
        return self.fail(reason, message)

    # -- ticks -----------------------------------------------------------------------------
    def poll(self) -> Status:
        if self.failure is not None:
            return self.fail(*self.failure)
        arm = self.plant.arm
        lost = self.plant.grasped_body() != self.held
        if self.state == "carry":
            if lost:
                arm.cancel()
                return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers on the way")
            if self.motion.state == "failed":
                return self.fail("TRACKING", f"TCP did not reach the handover pose "
                                 f"(error {self.motion.final_error_m * 1000:.1f} mm)")
            if self.motion.state == "done":
                if self.moves:
                    self.motion = arm.move_to(*self.moves.pop(0), self.spec.speed_mps)
                else:
                    self.state, self.t_state = "settle", self.now()
                    self._set_hold(True)
            self.feedback_message = f"carrying to the handover pose [{self.motion.remaining_m:.3f} m to go]"
            return Status.RUNNING
        if self.state == "settle":
            self.samples.append(self.plant.wrist.external.copy())
            if lost:
                return self._end_fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers before any pull")
            if self.now() - self.t_state >= 0.3 and len(self.samples) >= 5:
                base = np.median(np.array(self.samples), axis=0)
                self.mass_kg = max(0.0, -float(base[2]) / G)
                self.threshold_n = max(self.spec.min_pull_n, self.spec.weight_fraction * self.mass_kg * G)
                self.detector = PullDetector(self.plant, self.pull, base, self.threshold_n, self.spec.hold_s,
                                             self.spec.filter_s)
                self.plant.step_hooks.append(self.detector)
                self.state, self.t_wait = "wait", self.active_now()
            self.feedback_message = "offering [settling, taking the force baseline]"
            return Status.RUNNING
        det = self.detector
        if self.state == "wait":
            waited = self.active_now() - self.t_wait
            if det.t_detect is not None:
                self.state, self.t_state = "release", self.now()
                self.release_msg = (f"pull {det.value:.1f} N > {self.threshold_n:.1f} N for {self.spec.hold_s * 1000:.0f} ms "
                                    f"after {waited:.2f} s (object {self.mass_kg:.2f} kg by the wrist)")
            elif lost:
                return self._end_fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers before the pull "
                                      f"was felt (pull signal {det.value:.1f} N)")
            elif waited > self.spec.timeout_s:
                return self._end_fail("HANDOVER_TIMEOUT", f"nobody pulled within {self.spec.timeout_s:.1f} s "
                                      f"(largest pull {det.peak:.1f} N of {self.threshold_n:.1f} N); still holding "
                                      f"{self.plant.body_name(self.held)}")
            else:
                self.feedback_message = (f"waiting for the pull [{det.value:.1f}/{self.threshold_n:.1f} N, "
                                         f"{waited:.1f}/{self.spec.timeout_s:.0f} s]")
                return Status.RUNNING
        if self.state == "release":
            left, right = self.plant.finger_contacts()
            if self.held not in left and self.held not in right and arm.gripper_width() > 0.06:
                self._unhook()
                self._set_hold(False)
                pos, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()
                back = pos - self.pull * self.spec.retreat_m + np.array([0.0, 0.0, 0.03])
                self.motion = arm.move_to(back, orn, 0.1)
                self.state = "retreat"
            elif self.now() - self.t_state > 3.0:
                return self._end_fail("TIMEOUT", "the fingers still touch the object 3 s after letting go")
            self.feedback_message = f"releasing [{self.release_msg}]"
            return Status.RUNNING
        if self.state == "retreat":
            if self.motion.state == "failed":
                return self.fail("TRACKING", f"could not back off after the handover: TCP did not reach the back-off "
                                 f"pose (error {self.motion.final_error_m * 1000:.1f} mm)")
            if self.motion.state == "done":
                self.feedback_message = f"handed over [{self.release_msg}]"
                return Status.SUCCESS
            self.feedback_message = f"backing off [{self.motion.remaining_m:.3f} m to go; {self.release_msg}]"
            return Status.RUNNING
        return Status.RUNNING
