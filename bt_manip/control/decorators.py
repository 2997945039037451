"""Decorators: ``retry``, ``timeout`` (sim time) and ``inverter``."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status
from pydantic import Field

from ..spec.base import DecoratorSpec


class RetrySpec(DecoratorSpec):
    """Run the child again when it fails, up to ``attempts`` times in all.

    SUCCESS when the child succeeds; FAILURE when it has failed ``attempts`` times; RUNNING while
    it runs (and between attempts).
    """

    attempts: int = Field(..., ge=1, le=1000, description="Attempts in all, the first included.")


class TimeoutSpec(DecoratorSpec):
    """Fail the child if it runs longer than ``duration_s`` of sim time.

    SUCCESS/FAILURE as the child, if it finishes in time; FAILURE with reason ``TIMEOUT`` (the child
    is halted) when ``duration_s`` of sim time have passed; RUNNING otherwise.
    """

    duration_s: float = Field(..., gt=0, le=3600, description="Sim-time budget (s).")


class InverterSpec(DecoratorSpec):
    """Swap SUCCESS and FAILURE of the child; RUNNING stays RUNNING."""


def make_retry(spec: RetrySpec, ctx, child):
    return py_trees.decorators.Retry(ctx.name, child, num_failures=spec.attempts)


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
        self.finish_s = self.clock.now() + self.duration_s
        self.feedback_message = ""

    def update(self) -> Status:
        now = self.clock.now()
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


def make_inverter(spec: InverterSpec, ctx, child):
    return py_trees.decorators.Inverter(ctx.name, child)
