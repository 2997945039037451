"""The Safety decorator that the builder puts around every motion leaf.

Tick rules:

* SUCCESS when the wrapped motion succeeds and no emergency stop is latched.
* FAILURE with reason ``ESTOP`` as soon as an emergency stop is latched (the child is halted and
  not ticked again); otherwise FAILURE with the child's own reason.
* RUNNING while the child runs.

While its child runs, the decorator tells the plant's monitor which node is active (for events); the
monitor enforces the limits at every physics step, so the limits hold between ticks too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterator

import py_trees
from py_trees.common import Status

if TYPE_CHECKING:  # pragma: no cover
    from ..builder import NodeContext
    from .monitor import SafetyMonitor


class Safety(py_trees.decorators.Decorator):
    def __init__(self, child: py_trees.behaviour.Behaviour, ctx: "NodeContext"):
        super().__init__(name=f"Safety[{ctx.name}]", child=child)
        self.ctx = ctx
        self.reason: str | None = None
        self.monitor: "SafetyMonitor | None" = None

    def setup(self, **kwargs: Any) -> None:
        self.monitor = kwargs.get("monitor")

    def initialise(self) -> None:
        self.reason = None
        if self.monitor is not None:
            self.monitor.active_node = self.ctx.path

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.monitor is not None and self.monitor.estopped:
            if self.status != Status.RUNNING:
                self.initialise()
            if self.decorated.status == Status.RUNNING:
                self.decorated.stop(Status.INVALID)
            ev = self.monitor.estop
            self.reason = "ESTOP"
            self.feedback_message = f"ESTOP: {ev}"
            self.ctx.record_failure(self, "ESTOP", str(ev))
            self.stop(Status.FAILURE)
            self.status = Status.FAILURE
            yield self
            return
        yield from super().tick()

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.FAILURE:
            self.reason = getattr(self.decorated, "reason", None)
        m = self.monitor
        if m is not None:
            self.feedback_message = (
                f"limits [speed {m.plant.arm.speed_cap_mps:.2f} m/s, force {m.limits.max_force_n:.0f} N]"
            )
        return status

    def terminate(self, new_status: Status) -> None:
        if self.monitor is not None and self.monitor.active_node == self.ctx.path:
            self.monitor.active_node = None
