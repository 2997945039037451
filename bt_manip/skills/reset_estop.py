"""``reset_estop``: wait for the operator to acknowledge (reset) a latched emergency stop.

The leaf cannot clear the stop itself: only a person's deliberate action does (the scene's
``operator:``, or ``run.acknowledge_estop()`` between ticks; see :mod:`bt_manip.safety.operator`).
"""

from __future__ import annotations

from typing import ClassVar

from py_trees.common import Status
from pydantic import Field

from ..spec.base import NodeSpec
from .base import Skill


class ResetEstopSpec(NodeSpec):
    """Wait up to ``timeout_s`` for the operator to reset a latched emergency stop."""

    timeout_s: float = Field(30.0, gt=0, le=3600, description="Sim time to wait for the operator's reset (s).")


class ResetEstop(Skill):
    """Wait until an operator has reset the latched emergency stop; never resets it itself.

    SUCCESS when no stop is latched (at once when none was), or as soon as the operator's reset
    has cleared it; the arm holds where it is. The reset is the operator's: a scripted operator in
    the scene (``operator: {acknowledge_after_s: ...}``) or ``run.acknowledge_estop()`` between
    ticks, and it takes effect only once the stop's cause is gone. FAILURE with
    ``ESTOP_NOT_CLEARED`` when the stop is still latched after ``timeout_s``; the message says why
    (nobody acknowledged it, or the cause is still there). RUNNING while waiting. Not a motion: it
    moves nothing.

    A run whose stop was reset and whose tree then succeeds exits with code 0; the report lists
    the stop, the operator's reset (and any refused press) among its safety events.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("ESTOP_NOT_CLEARED",)

    def start(self) -> None:
        self.t0 = self.now()
        self.monitor = getattr(self.plant, "safety", None)
        self.waiting_for = self.monitor.estop if self.monitor is not None else None

    def poll(self) -> Status:
        m = self.monitor
        waited = self.now() - self.t0
        if m is None or not m.estopped:
            ev = self.waiting_for
            if ev is None:
                self.feedback_message = "no emergency stop latched"
            else:
                self.feedback_message = (f"the operator reset the {ev.cause} stop of t={ev.sim_time_s:.2f} s "
                                         f"[waited {waited:.2f} s]")
            return Status.SUCCESS
        ev = m.estop
        self.waiting_for = ev
        why = m.cause_present()
        refused = [e for e in m.events if e.kind == "reset_refused" and e.sim_time_s >= self.t0]
        if waited > self.spec.timeout_s:
            if why is None and not refused:
                what = "no operator acknowledged it (the cause is gone)"
            elif why is None:
                what = f"{len(refused)} press(es) of reset refused while its cause was there; none since"
            else:
                what = f"the cause is still there: {why}"
                if not refused:
                    what += "; no operator acknowledged it"
            return self.fail("ESTOP_NOT_CLEARED", f"{ev.cause} stop not reset after {self.spec.timeout_s:.1f} s: "
                             f"{what}")
        state = f"cause still there: {why}" if why is not None else "cause gone, waiting for the operator's reset"
        self.feedback_message = f"waiting [{waited:.1f}/{self.spec.timeout_s:.1f} s: {state}]"
        return Status.RUNNING
