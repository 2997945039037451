"""Shared machinery of motion skills: start a Cartesian move on the plant and poll it."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from .base import Skill


class MotionSkill(Skill):
    """A skill that runs one or more straight-line TCP moves (phases) in order.

    Subclasses build ``self.phases`` (list of (label, pos, orn, speed_mps)) in :meth:`plan` and may
    react at the end of each phase in :meth:`on_phase_done`.
    """

    #: Position tolerance (m) of a phase by label where it is not the arm's 2 mm (a via point).
    phase_tol_m: dict[str, float] = {}

    def start(self) -> None:
        self.phases: list[tuple[str, np.ndarray, np.ndarray, float]] = []
        self.phase = -1
        self.motion = None
        self.plan_failed: tuple[str, str] | None = None
        self.plan()
        if self.plan_failed is None:
            self._next_phase()

    def plan(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def on_phase_done(self, label: str) -> Status | None:
        """Return a final status to stop early, or None to go on."""
        return None

    def on_finished(self) -> Status:
        return Status.SUCCESS

    def check_during(self, label: str) -> Status | None:
        """Called every tick while a phase runs; return a status to end the skill."""
        return None

    def refuse(self, reason: str, message: str) -> None:
        self.plan_failed = (reason, message)

    def _next_phase(self) -> None:
        if self.motion is not None:
            self.feedback_message = (f"done [{self.phase + 1}/{len(self.phases)} phases, final error "
                                     f"{self.motion.final_error_m * 1000:.2f} mm]")
        self.phase += 1
        if self.phase < len(self.phases):
            label, pos, orn, speed = self.phases[self.phase]
            self.motion = self.plant.arm.move_to(pos, orn, speed, pos_tol_m=self.phase_tol_m.get(label, 0.002))
        else:
            self.motion = None

    def poll(self) -> Status:
        if self.plan_failed is not None:
            return self.fail(*self.plan_failed)
        while True:
            if self.motion is None:
                return self.on_finished()
            label = self.phases[self.phase][0]
            m = self.motion
            if m.state == "running":
                early = self.check_during(label)
                if early is not None:
                    self.plant.arm.cancel()
                    return early
                self.feedback_message = (
                    f"{label} [{self.phase + 1}/{len(self.phases)}: {m.remaining_m:.3f} m to go, "
                    f"speed {m.v:.3f}/{m.max_speed_mps:.2f} m/s]"
                )
                return Status.RUNNING
            if m.state == "failed":
                return self.fail("TRACKING", f"{label}: TCP did not reach the goal "
                                 f"(error {m.final_error_m * 1000:.1f} mm)")
            result = self.on_phase_done(label)
            if result is not None:
                return result
            self._next_phase()

    def cancel(self) -> None:
        if self.plant is not None:
            self.plant.arm.cancel()

    def check_reachable(self, label: str, pos, orn) -> bool:
        ok, err = self.plant.arm.reachable(pos, orn)
        if not ok:
            self.refuse("IK_UNREACHABLE", f"{label} pose {np.round(pos, 3).tolist()} is out of reach "
                        f"(IK error {err * 1000:.0f} mm)")
        return ok
