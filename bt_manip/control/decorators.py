"""Decorators: ``retry``, ``repeat``, ``timeout`` (sim time), ``inverter``, ``force_success``,
``force_failure``; py_trees' own classes where py_trees has them."""

from __future__ import annotations

from typing import Any, ClassVar

import py_trees
from py_trees.common import Status
from pydantic import Field

from ..context import reason_of
from ..spec.base import DecoratorSpec


class RetrySpec(DecoratorSpec):
    """Run the child again when it fails, up to ``attempts`` times in all.

    SUCCESS when the child succeeds; FAILURE when it has failed ``attempts`` times; RUNNING while
    it runs (and between attempts). A failed attempt ends its tick: the next attempt starts on the
    next tick. There is no upper limit on ``attempts``; to wait for something, bound the time
    instead (``wait_until``, or a ``timeout`` around the retry).
    """

    attempts: int = Field(..., ge=1, description="Attempts in all, the first included (no upper limit).")


class RepeatSpec(DecoratorSpec):
    """Run the child ``count`` times in a row, each time it succeeds (py_trees ``Repeat``).

    SUCCESS when the child has succeeded ``count`` times; FAILURE as soon as it fails (with its
    reason); RUNNING while it runs and between repetitions (one tick per repetition). There is no
    upper limit on ``count``; bound the time with a ``timeout`` around it where that matters.
    """

    count: int = Field(..., ge=1, description="Successes needed in all (no upper limit).")


class TimeoutSpec(DecoratorSpec):
    """Fail the child if it runs longer than ``duration_s`` of active sim time.

    SUCCESS/FAILURE as the child, if it finishes in time; FAILURE with reason ``TIMEOUT`` (the child
    is halted) when ``duration_s`` have passed; RUNNING otherwise. Time spent in safety protective
    stops (a person too close) does not count.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("TIMEOUT",)

    duration_s: float = Field(..., gt=0, le=3600, description="Sim-time budget (s).")


class InverterSpec(DecoratorSpec):
    """Swap SUCCESS and FAILURE of the child; RUNNING stays RUNNING.

    A FAILURE made from a child's SUCCESS has the reason ``INVERTED``.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("INVERTED",)


class ForceSuccessSpec(DecoratorSpec):
    """SUCCESS when the child succeeds or fails; RUNNING while it runs (py_trees ``FailureIsSuccess``)."""


class ForceFailureSpec(DecoratorSpec):
    """FAILURE when the child succeeds (with ``reason``, default ``FORCED_FAILURE``) or fails (with the
    child's reason); RUNNING while it runs (py_trees ``SuccessIsFailure``)."""

    REASONS: ClassVar[tuple[str, ...]] = ("FORCED_FAILURE",)

    reason: str = Field("FORCED_FAILURE", pattern=r"^[A-Z][A-Z0-9_]*$",
                        description="Failure reason when the child succeeded.")


class Retry(py_trees.decorators.Retry):
    """py_trees' Retry, with a feedback message that counts attempts and names the last failure."""

    def update(self) -> Status:
        status = super().update()
        n, failed = self.num_failures, self.failures
        if status == Status.SUCCESS:
            self.feedback_message = f"succeeded on attempt {failed + 1} of {n}"
        elif status == Status.FAILURE:
            self.feedback_message = f"failed all {n} attempts (last: {_reason(self.decorated)})"
        elif self.decorated.status == Status.FAILURE:
            self.feedback_message = f"attempt {failed} of {n} failed ({_reason(self.decorated)}); trying again"
        else:
            self.feedback_message = f"attempt {failed + 1} of {n}"
        return status


def _reason(node) -> str:
    return reason_of(node) or "FAILURE"


def make_retry(spec: RetrySpec, ctx, child):
    return Retry(ctx.name, child, num_failures=spec.attempts)


def make_repeat(spec: RepeatSpec, ctx, child):
    return py_trees.decorators.Repeat(ctx.name, child, num_success=spec.count)


class SimTimeout(py_trees.decorators.Decorator):
    """py_trees' Timeout measured on the plant's sim clock instead of the wall clock."""

    def __init__(self, name: str, child, duration_s: float, ctx):
        super().__init__(name=name, child=child)
        self.duration_s = duration_s
        self.ctx = ctx
        self.clock = None
        self.finish_s = 0.0
        self.reason: str | None = None

    def setup(self, **kwargs: Any) -> None:
        self.clock = kwargs.get("clock")

    def initialise(self) -> None:
        self.reason = None
        self.finish_s = self.clock.active_now() + self.duration_s
        self.feedback_message = ""

    def update(self) -> Status:
        now = self.clock.active_now()
        if self.decorated.status == Status.RUNNING and now >= self.finish_s:
            self.decorated.stop(Status.INVALID)
            self.reason = "TIMEOUT"
            self.feedback_message = f"TIMEOUT: {self.duration_s:.2f} s of sim time elapsed"
            self.ctx.record_failure(self, "TIMEOUT", self.feedback_message)
            return Status.FAILURE
        if self.decorated.status == Status.RUNNING:
            self.feedback_message = f"remaining {self.finish_s - now:.2f}/{self.duration_s:.2f} s"
        return self.decorated.status


def make_timeout(spec: TimeoutSpec, ctx, child):
    return SimTimeout(ctx.name, child, spec.duration_s, ctx)


class _Reasoned:
    """Mixin: a decorator that leaves its own reason when it turns a SUCCESS into a FAILURE."""

    forced_reason = "FAILURE"
    ctx: Any = None
    reason: str | None = None

    def initialise(self) -> None:
        self.reason = None

    def update(self) -> Status:
        status = super().update()  # type: ignore[misc]
        child = self.decorated  # type: ignore[attr-defined]
        if status == Status.FAILURE and child.status == Status.SUCCESS:
            self.reason = self.forced_reason
            if self.ctx is not None:
                self.ctx.record_failure(self, self.reason, f"{child.name} succeeded, {self.ctx.kind} made it fail")
        else:
            self.reason = None
        return status


class Inverter(_Reasoned, py_trees.decorators.Inverter):
    """py_trees' Inverter; a FAILURE made from a SUCCESS has the reason ``INVERTED``."""

    forced_reason = "INVERTED"


class ForceFailure(_Reasoned, py_trees.decorators.SuccessIsFailure):
    """py_trees' SuccessIsFailure with a reason code for the forced FAILURE."""


def make_inverter(spec: InverterSpec, ctx, child):
    node = Inverter(ctx.name, child)
    node.ctx = ctx
    return node


def make_force_success(spec: ForceSuccessSpec, ctx, child):
    return py_trees.decorators.FailureIsSuccess(ctx.name, child)


def make_force_failure(spec: ForceFailureSpec, ctx, child):
    node = ForceFailure(ctx.name, child)
    node.forced_reason = spec.reason
    node.ctx = ctx
    return node
