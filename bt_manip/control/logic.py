"""Pure-logic leaves: ``success``, ``failure``, ``running`` and ``set_value``. They need no plant."""

from __future__ import annotations

import copy
from typing import Any

from py_trees.common import Status
from pydantic import Field

from ..skills.base import Skill
from ..spec.base import BBWrite, NodeSpec


class SuccessSpec(NodeSpec):
    """Always SUCCESS."""


class FailureSpec(NodeSpec):
    """Always FAILURE, with ``reason`` (default ``FAILURE``) for fallbacks to react to."""

    reason: str = Field("FAILURE", pattern=r"^[A-Z][A-Z0-9_]*$", description="Failure reason code.")


class RunningSpec(NodeSpec):
    """Always RUNNING (use under a ``timeout`` or a ``parallel``)."""


class Success(Skill):
    """SUCCESS on every tick; never FAILURE or RUNNING."""

    needs_plant = False

    def poll(self) -> Status:
        self.feedback_message = "success"
        return Status.SUCCESS


class Failure(Skill):
    """FAILURE with the spec's reason on every tick; never SUCCESS or RUNNING."""

    needs_plant = False

    def poll(self) -> Status:
        return self.fail(self.spec.reason, "failure leaf")


class Running(Skill):
    """RUNNING on every tick; never SUCCESS or FAILURE."""

    needs_plant = False

    def poll(self) -> Status:
        self.feedback_message = f"running [t {self.now():.2f} s]"
        return Status.RUNNING


class SetValueSpec(NodeSpec):
    """Write ``value`` to the blackboard key ``key`` (py_trees ``SetBlackboardVariable``)."""

    key: BBWrite = Field(..., description="Blackboard key to write.")
    value: Any = Field(..., description="A number, string, true/false, null, or a list or mapping of them.")


class SetValue(Skill):
    """Write a constant to the blackboard.

    SUCCESS on every tick, after writing ``value`` to ``key``; never FAILURE or RUNNING.
    """

    needs_plant = False

    def poll(self) -> Status:
        self.write("key", copy.deepcopy(self.spec.value))
        self.feedback_message = f"{self.spec.key} = {self.spec.value!r}"
        return Status.SUCCESS
