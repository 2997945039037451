"""``reset_estop``: wait until the cause of a latched emergency stop is gone, then clear it."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from ..skills.base import Skill
from ..spec.base import NodeSpec


class ResetEstopSpec(NodeSpec):
    """Clear a latched emergency stop once its cause is gone, waiting up to ``timeout_s``."""

    timeout_s: float = Field(30.0, gt=0, le=3600, description="Sim time to wait for the cause to go (s).")


class ResetEstop(Skill):
    """Reset the emergency stop, only once its cause is gone.

    SUCCESS when no stop is latched, or when the latched stop's cause is gone (the person is back
    beyond the protective-stop distance, the wrist force is under ``max_force_n`` and the arm no
    longer yields, the link no longer touches what it hit): the stop is cleared and the arm holds
    where it is. FAILURE with ``ESTOP_NOT_CLEARED`` when the cause is still there after
    ``timeout_s``. RUNNING while waiting. Not a motion: it moves nothing.

    A run whose tree resets a stop and then succeeds exits with code 0; the report lists the stop
    and the reset among its safety events.
    """

    def start(self) -> None:
        self.t0 = self.now()
        self.monitor = getattr(self.plant, "safety", None)

    def poll(self) -> Status:
        m = self.monitor
        if m is None or not m.estopped:
            self.feedback_message = "no emergency stop latched"
            return Status.SUCCESS
        ev = m.estop
        why = m.cause_present()
        waited = self.now() - self.t0
        if why is None and m.reset():
            self.feedback_message = f"reset the {ev.cause} stop of t={ev.sim_time_s:.2f} s [waited {waited:.2f} s]"
            return Status.SUCCESS
        if waited > self.spec.timeout_s:
            return self.fail("ESTOP_NOT_CLEARED", f"{ev.cause} stop still has its cause after "
                             f"{self.spec.timeout_s:.1f} s: {why}")
        self.feedback_message = f"waiting [{waited:.1f}/{self.spec.timeout_s:.1f} s: {why}]"
        return Status.RUNNING
