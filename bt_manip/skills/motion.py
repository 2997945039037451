"""Shared machinery of motion skills: start a Cartesian move on the plant and poll it."""

from __future__ import annotations

import inspect
import math

import numpy as np
from py_trees.common import Status

from .base import Skill


def ik_miss(perr: float, oerr: float, tol_m: float, tol_rad: float) -> str:
    """Why an IK solve missed its pose, with both errors and which one is over its tolerance:
    ``IK position error 12.0 mm, over the tolerance 3 mm; orientation 0.3 deg``, ``IK orientation
    error 5.3 deg, over the tolerance 1.7 deg; position 0.4 mm``, or ``IK error 12.0 mm and 63.4 deg,
    over the tolerances 3 mm and 1.7 deg``."""
    mm, deg, tol_mm, tol_deg = perr * 1000, math.degrees(oerr), tol_m * 1000, math.degrees(tol_rad)
    if perr > tol_m and oerr > tol_rad:
        return f"IK error {mm:.1f} mm and {deg:.1f} deg, over the tolerances {tol_mm:.0f} mm and {tol_deg:.1f} deg"
    if oerr > tol_rad:
        return f"IK orientation error {deg:.1f} deg, over the tolerance {tol_deg:.1f} deg; position {mm:.1f} mm"
    return f"IK position error {mm:.1f} mm, over the tolerance {tol_mm:.0f} mm; orientation {deg:.1f} deg"


def reach_tolerances() -> tuple[float, float]:
    """The tolerances (m, rad) of ``Panda.reachable`` (its defaults, so the two cannot drift apart)."""
    from ..plant.panda import Panda

    params = inspect.signature(Panda.reachable).parameters
    return float(params["tol_m"].default), float(params["tol_rad"].default)


def unreachable_why(arm, pos, orn, tol_m: float | None = None, tol_rad: float | None = None) -> str:
    """:func:`ik_miss` for a pose ``arm.reachable`` refused: the same solve on the kinematic copy,
    from the arm's present angles, which also gives the orientation error."""
    d_m, d_rad = reach_tolerances()
    _, perr, oerr = arm.kin.solve(np.asarray(pos, dtype=float), np.asarray(orn, dtype=float), arm.q())
    return ik_miss(perr, oerr, d_m if tol_m is None else tol_m, d_rad if tol_rad is None else tol_rad)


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
        #: Why a phase ran slower than it asked, once per cause (see :meth:`speed_notes`).
        self._slow: dict[str, str] = {}
        self._cap_low = math.inf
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
        self._note_slow_phase()
        if self.motion is not None and self._slow:
            self.feedback_message = self.feedback_message[:-1] + "; " + "; ".join(self._slow.values()) + "]"
        self.phase += 1
        if self.phase < len(self.phases):
            label, pos, orn, speed = self.phases[self.phase]
            self.motion = self.plant.arm.move_to(pos, orn, speed, pos_tol_m=self.phase_tol_m.get(label, 0.002))
            self._note_capped_request(label, speed)
            self._cap_low = math.inf
        else:
            self.motion = None

    # -- speed: say when a phase could not go as fast as it asked ------------------------------
    def _note_capped_request(self, label: str, speed: float) -> None:
        lim = getattr(self.ctx.safety, "max_tcp_speed_mps", None)
        if lim is not None and speed > lim + 1e-9 and "limit" not in self._slow:
            self._slow["limit"] = (f"{label} asked {speed:.2f} m/s, above the safety limit max_tcp_speed_mps "
                                   f"{lim:.2f} m/s: capped")
        m = self.motion
        v_reach = math.sqrt(max(0.0, m.accel_mps2 * m.length))  # accelerate half way, brake the rest
        if v_reach < 0.9 * min(speed, lim or speed) and "short" not in self._slow:
            self._slow["short"] = (f"{label} asked {speed:.2f} m/s over {m.length:.3f} m: at "
                                   f"{m.accel_mps2:.1f} m/s^2 it peaks at {v_reach:.2f} m/s")

    def _note_slow_phase(self) -> None:
        """After a phase: the separation law (a person near) held the arm below the speed it asked."""
        if self.motion is None or not self.phases or self.phase < 0:
            return
        asked = self.phases[self.phase][3]
        if self._cap_low < 0.98 * asked and "person" not in self._slow:
            self._slow["person"] = (f"{self.phases[self.phase][0]} asked {asked:.2f} m/s; the separation law "
                                    f"held it to {self._cap_low:.2f} m/s (a person near)")

    def speed_notes(self) -> list[str]:
        """Why phases went slower than they asked (a safety limit, a short stroke, a person near);
        :meth:`poll` appends them to the final feedback, so the report has them too."""
        return list(self._slow.values())

    def poll(self) -> Status:
        if self.plan_failed is not None:
            return self.fail(*self.plan_failed)
        while True:
            if self.motion is None:
                status = self.on_finished()
                notes = "; ".join(self.speed_notes())
                if notes and notes not in self.feedback_message:
                    self.feedback_message += f" ({notes})"
                return status
            label = self.phases[self.phase][0]
            m = self.motion
            if m.state == "running":
                cap = getattr(getattr(self.plant, "safety", None), "commanded_cap_mps", math.inf)
                if m.v > 0.0 or m.s > 0.0:
                    self._cap_low = min(self._cap_low, cap)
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
        ok, _ = self.plant.arm.reachable(pos, orn)
        if not ok:
            self.refuse("IK_UNREACHABLE", f"{label} pose {np.round(pos, 3).tolist()} is out of reach "
                        f"({unreachable_why(self.plant.arm, pos, orn)})")
        return ok
