"""The operator: the person who resets a latched emergency stop, and the only one who can.

An emergency stop is reset by a person's deliberate action (ISO 13850 5.4: the reset of an
emergency stop is a manual action, and it must not restart the machine by itself), never by the
program that was stopped. The task cannot issue that action: :meth:`SafetyMonitor.acknowledge_estop`
refuses any call made while the tree is being ticked, and the ``reset_estop`` leaf only waits
for the acknowledgement. Three channels reach it:

* a scene's ``operator:`` block, a scripted operator (this module's :class:`ScriptedOperator`, a
  plant step hook, so it acts between ticks): acknowledgements at fixed sim times
  (``acknowledge_estop_at_s``), and/or ``acknowledge_after_s`` after each e-stop, tried again every
  ``retry_s`` while the stop's cause is still there;
* the Python API, between ticks: ``run.acknowledge_estop()`` (an observer's ``on_tick``) or
  ``tree.bt_run.acknowledge_estop()``;
* nothing else: with no operator a latched stop stays latched, ``reset_estop`` fails with
  ``ESTOP_NOT_CLEARED`` on its timeout and the run ends with exit code 3.

An acknowledgement takes effect only once the stop's cause is gone (the person beyond the
protective-stop distance, the push over, the link free); one made while the cause is still there
is refused and logged as a ``reset_refused`` event with the reason. A reset clears the latch only:
the arm keeps holding where it is until a motion starts again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, field_validator

from ..spec.base import Spec

if TYPE_CHECKING:  # pragma: no cover
    from ..plant.plant import Plant


class OperatorSpec(Spec):
    """A scripted operator who acknowledges (resets) latched emergency stops."""

    acknowledge_estop_at_s: tuple[float, ...] = Field(
        (), description="Sim times (s) at which the operator presses the e-stop reset, latched stop or not.")
    acknowledge_after_s: float | None = Field(
        None, gt=0, le=3600, description="Press the reset this long (s) after each emergency stop; none: only "
        "at acknowledge_estop_at_s.")
    retry_s: float = Field(1.0, gt=0, le=600, description="While a stop's cause is still there, press the reset "
                           "again this often (s) (acknowledge_after_s only).")

    @field_validator("acknowledge_estop_at_s")
    @classmethod
    def _times(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        for t in v:
            if not (0.0 <= t <= 36000.0):  # also refuses NaN
                raise ValueError(f"time {t} must be in [0, 36000] s")
        return tuple(sorted(v))


class ScriptedOperator:
    """Plant step hook: presses the e-stop reset as its :class:`OperatorSpec` says."""

    def __init__(self, spec: OperatorSpec):
        self.spec = spec
        self._at = list(spec.acknowledge_estop_at_s)
        self._next_try: float | None = None
        self._seen_estop = None
        #: Acknowledgements made (sim time, accepted).
        self.presses: list[tuple[float, bool]] = []

    def __call__(self, plant: "Plant") -> None:
        m = plant.safety
        if m is None:
            return
        t = plant.sim_time
        press = False
        while self._at and t + 1e-9 >= self._at[0]:
            self._at.pop(0)
            press = True
        after = self.spec.acknowledge_after_s
        if after is not None and m.estop is not None:
            if m.estop is not self._seen_estop:  # a new stop: the operator comes after `after` s
                self._seen_estop = m.estop
                self._next_try = m.estop.sim_time_s + after
            if self._next_try is not None and t + 1e-9 >= self._next_try:
                press = True
                self._next_try = t + self.spec.retry_s
        if press and m.estop is not None:
            self.presses.append((t, m.acknowledge_estop("scripted operator")))
