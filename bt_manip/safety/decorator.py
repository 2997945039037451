"""The Safety decorator that the builder puts around every motion leaf.

Tick rules:

* SUCCESS when the wrapped motion succeeds and no emergency stop is latched.
* FAILURE with reason ``ESTOP`` as soon as an emergency stop is latched (the child is halted and
  not ticked again); FAILURE with ``HUMAN_BLOCKING`` when a protective stop for a person has lasted
  longer than the task's ``human_patience_s`` while the child runs (the child is halted), and with
  ``BLOCKED`` when the arm has been yielding that long to a force above the force limit;
  otherwise FAILURE with the child's own reason.
* RUNNING while the child runs (also while a protective stop holds the arm).

The child's motor commands reach the arm only through the decorator: it ticks the child inside
the monitor's motion scope (:meth:`SafetyMonitor.motion_scope`), and the arm refuses any command
issued outside every scope (the run ends with an emergency stop naming the node).

While its child runs, the decorator tells the plant's monitor which node is active (for events)
and which objects the motion means to touch (its grasp target, for collision detection); the
monitor enforces the limits at every physics step, so the limits hold between ticks too.

The grasp target of a motion is what its ``contact_targets()`` method returns, if it has one;
otherwise the objects named by the grasps or object estimates it reads from the blackboard. A
target stays allowed until a later motion names another.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import Status

if TYPE_CHECKING:  # pragma: no cover
    from ..context import NodeContext
    from .monitor import SafetyMonitor


def _names_in(value: Any, out: set[str]) -> None:
    if isinstance(value, (list, tuple)):
        for v in value:
            _names_in(v, out)
        return
    obj = getattr(value, "object", None)
    if isinstance(obj, str):
        out.add(obj)
    elif hasattr(value, "position_m") and isinstance(getattr(value, "name", None), str):
        out.add(value.name)


def contact_targets(child: py_trees.behaviour.Behaviour) -> set[str]:
    """Scene objects a motion leaf intends to touch."""
    fn = getattr(child, "contact_targets", None)
    if callable(fn):
        return set(fn())
    out: set[str] = set()
    spec = getattr(child, "spec", None)
    read = getattr(child, "read", None)
    if spec is None or read is None or not hasattr(spec, "bb_reads"):
        return out
    for fname in spec.bb_reads():
        try:
            _names_in(read(fname), out)
        except KeyError:
            continue
    return out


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
            self.monitor.guard_active(self, True)
            if self.monitor.plant is not None:
                self.monitor.set_grasp_targets(contact_targets(self.decorated))

    def _fail(self, reason: str, message: str) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        if self.decorated.status == Status.RUNNING:
            self.decorated.stop(Status.INVALID)
        self.reason = reason
        self.feedback_message = f"{reason}: {message}"
        self.ctx.record_failure(self, reason, message)
        self.stop(Status.FAILURE)
        self.status = Status.FAILURE
        yield self

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        m = self.monitor
        if m is not None and m.estopped:
            yield from self._fail("ESTOP", str(m.estop))
            return
        patience = m.limits.human_patience_s if m is not None else 0.0
        if (m is not None and self.decorated.status == Status.RUNNING and m.stop_run_s > patience):
            if getattr(m, "_stop_cause", "human_distance") == "force":
                # No person: the arm has been yielding to a push above the force limit all along.
                yield from self._fail(
                    "BLOCKED", f"yielding to a force above {m.limits.compliance_force_n:.0f} N for "
                    f"{m.stop_run_s:.1f} s, longer than the patience of {patience:.1f} s (wrist force "
                    f"{m.force_n:.1f} N)")
            else:
                d = m.human_distance_m
                where = f"person at {d:.3f} m" if d is not None else "no person in view now"
                yield from self._fail(
                    "HUMAN_BLOCKING", f"protective stop for {m.stop_run_s:.1f} s, longer than the patience "
                    f"of {patience:.1f} s ({where})")
            return
        if m is None:
            yield from super().tick()
            return
        with m.motion_scope(self.ctx.path):  # the arm takes motor commands only inside it
            yield from super().tick()

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.FAILURE:
            self.reason = getattr(self.decorated, "reason", None)
        m = self.monitor
        if m is not None:
            d = "-" if m.human_distance_m is None else f"{m.human_distance_m:.2f} m"
            self.feedback_message = (
                f"limits [speed {m.speed_limit_mps:.2f} m/s, force {m.limits.max_force_n:.0f} N, "
                f"person {d}]"
            )
        return status

    def terminate(self, new_status: Status) -> None:
        if self.monitor is not None:
            self.monitor.guard_active(self, False)
            if self.monitor.active_node == self.ctx.path:
                self.monitor.active_node = None
