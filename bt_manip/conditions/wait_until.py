"""``wait_until``: wait until a condition has held for a stretch of sim time, or give up."""

from __future__ import annotations

from typing import Any, ClassVar

import py_trees
from py_trees.common import Status
from pydantic import Field, model_validator

from ..context import reason_of
from ..spec.base import NodeSpec


class WaitUntilSpec(NodeSpec):
    """Tick ``condition`` every tick until it has been SUCCESS on every tick for ``for_s`` s of sim
    time; fail with ``reason`` after ``timeout_s``."""

    category: ClassVar[str] = "decorator"
    node_fields: ClassVar[tuple[str, ...]] = ("condition",)

    condition: NodeSpec = Field(..., description="A condition node (check, human_clear, object_in_gripper, an "
                                                 "inverter of one, ...), ticked once per tick.")
    for_s: float = Field(0.0, ge=0, le=600,
                         description="Sim time (s) the condition must hold without a break; 0: the first SUCCESS.")
    timeout_s: float = Field(60.0, gt=0, le=3600, description="Sim time (s) to wait before failing with reason.")
    reason: str = Field("TIMEOUT", pattern=r"^[A-Z][A-Z0-9_]*$",
                        description="Failure reason when timeout_s passes first.")

    @model_validator(mode="after")
    def _times(self) -> "WaitUntilSpec":
        if self.timeout_s < self.for_s:
            raise ValueError(f"timeout_s {self.timeout_s} s is shorter than for_s {self.for_s} s: "
                             "the wait could never succeed")
        return self

    def cross_check(self, task):
        reg = task.registry
        if reg is None:
            return []
        for node in self.condition.walk():
            nt = reg.get(node.kind)
            if nt is not None and nt.motion:
                return [("condition", f"the condition of wait_until must not move the robot ('{node.kind}' at "
                                      f"{node.src} is a motion node)")]
        return []


class WaitUntil(py_trees.decorators.Decorator):
    """Re-tick the condition every tick; a FAILURE (or RUNNING) restarts the count.

    SUCCESS when the condition has been SUCCESS on every tick for ``for_s`` s of sim time (on its
    first SUCCESS when ``for_s`` is 0); FAILURE with ``reason`` (default ``TIMEOUT``) when
    ``timeout_s`` s of sim time have passed first (the condition is halted); RUNNING otherwise,
    with the time held and waited in the feedback. Sim time counts protective stops too: a person
    standing near the arm is exactly what one waits out.
    """

    def __init__(self, name: str, child, spec: WaitUntilSpec, ctx):
        super().__init__(name=name, child=child)
        self.spec = spec
        self.ctx = ctx
        self.clock = None
        self.reason: str | None = None

    def setup(self, **kwargs: Any) -> None:
        self.clock = kwargs.get("clock")

    def initialise(self) -> None:
        self.reason = None
        self.t0 = self.clock.now()
        self.held_since: float | None = None
        self.feedback_message = ""

    def update(self) -> Status:
        now = self.clock.now()
        s = self.spec
        if self.decorated.status == Status.SUCCESS:
            if self.held_since is None:
                self.held_since = now
            held = now - self.held_since
            if held >= s.for_s - 1e-9:
                self.feedback_message = f"held for {held:.2f}/{s.for_s:.2f} s after {now - self.t0:.2f} s"
                return Status.SUCCESS
        else:
            self.held_since = None
            held = 0.0
        waited = now - self.t0
        if waited >= s.timeout_s:
            why = "" if self.decorated.status == Status.SUCCESS else \
                f"; last: {reason_of(self.decorated) or self.decorated.status.name}"
            if self.decorated.status == Status.RUNNING:
                self.decorated.stop(Status.INVALID)
            self.reason = s.reason
            self.feedback_message = (f"{s.reason}: the condition did not hold for {s.for_s:.2f} s within "
                                     f"{s.timeout_s:.1f} s{why}")
            self.ctx.record_failure(self, s.reason, self.feedback_message.split(": ", 1)[1])
            return Status.FAILURE
        state = "holds" if self.decorated.status == Status.SUCCESS else \
            (reason_of(self.decorated) or self.decorated.status.name).lower()
        self.feedback_message = (f"waiting [{state}; held {held:.2f}/{s.for_s:.2f} s, waited "
                                 f"{waited:.1f}/{s.timeout_s:.0f} s]")
        return Status.RUNNING


def make_wait_until(spec: WaitUntilSpec, ctx, child):
    return WaitUntil(ctx.name, child, spec, ctx)
