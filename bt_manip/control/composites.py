"""Composites: ``sequence``, ``selector`` (fallback) and ``parallel``, on py_trees' own classes.

``selector`` with ``on_failure: [REASON, ...]`` is a fallback that reacts only to the listed failure
reasons: a child failing for another reason fails the selector at once, with that reason.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterator
from typing import Literal

import py_trees
from py_trees.common import Status
from pydantic import Field, model_validator

from ..context import reason_of
from ..errors import did_you_mean
from ..spec.base import CompositeSpec

#: A failure reason code, as skills write them.
REASON_PATTERN = r"^[A-Z][A-Z0-9_]*$"


class SequenceSpec(CompositeSpec):
    """Tick children in order.

    SUCCESS when every child has succeeded; FAILURE as soon as one child fails; RUNNING while the
    current child runs. With ``memory: true`` (default) a running sequence resumes at the running
    child; with ``memory: false`` it is reactive and re-ticks from the first child every tick.
    """

    memory: bool = Field(True, description="Resume at the running child (true) or re-tick from the start (false).")


class SelectorSpec(CompositeSpec):
    """Fallback: tick children in order until one does not fail.

    SUCCESS as soon as a child succeeds; FAILURE when every child has failed (with the last
    child's reason); RUNNING while the current child runs. ``memory: true`` (default) resumes at
    the running child; ``memory: false`` is reactive: higher-priority children are re-checked every
    tick, and a running lower-priority child is halted when one of them no longer fails. With
    ``on_failure`` the selector moves on only when a child fails for one of the listed reasons; a
    child failing for any other reason fails the selector at once, with that reason.
    """

    memory: bool = Field(True, description="Resume at the running child (true) or re-check from the first (false).")
    on_failure: tuple[str, ...] | None = Field(
        None, min_length=1, description="Failure reasons to fall back on (e.g. [NO_CONTACT, SLIPPED]); "
        "other reasons fail the selector. Default: fall back on any failure.")

    def cross_check(self, task):
        out = []
        for i, reason in enumerate(self.on_failure or ()):
            if not re.match(REASON_PATTERN, reason):
                out.append((f"on_failure[{i}]", f"'{reason}' is not a reason code (UPPER_CASE, e.g. NO_CONTACT)"))
            elif task.reasons and reason not in task.reasons:
                out.append((f"on_failure[{i}]", f"no node kind produces the failure reason '{reason}'"
                                                f"{did_you_mean(reason, task.reasons)}; reasons are listed "
                                                "in each kind's docs (bt skills)"))
        return out


class ParallelSpec(CompositeSpec):
    """Tick every child each tick.

    ``policy: success_on_all``: SUCCESS when all children have succeeded; ``success_on_one``:
    SUCCESS when any child succeeds. FAILURE as soon as any child fails. RUNNING otherwise. With
    ``synchronise: true`` children that already succeeded are not ticked again.
    """

    policy: Literal["success_on_all", "success_on_one"] = Field(
        "success_on_all", description="success_on_all: SUCCESS when every child has succeeded; "
        "success_on_one: SUCCESS when one has.")
    synchronise: bool = Field(True, description="Skip children that already succeeded (success_on_all only).")

    @model_validator(mode="after")
    def _synchronise_only_for_all(self) -> "ParallelSpec":
        if self.policy == "success_on_one" and "synchronise" in self.model_fields_set:
            raise ValueError("'synchronise' applies to policy success_on_all only (success_on_one ends at the "
                             "first success); leave it out")
        return self


def make_sequence(spec: SequenceSpec, ctx, children):
    return py_trees.composites.Sequence(ctx.name, memory=spec.memory, children=children)


def make_selector(spec: SelectorSpec, ctx, children):
    if spec.on_failure:
        return ReasonSelector(ctx.name, spec.memory, children, spec.on_failure)
    return py_trees.composites.Selector(ctx.name, memory=spec.memory, children=children)


class ReasonSelector(py_trees.composites.Selector):
    """py_trees' Selector that falls back only on the listed failure reasons.

    SUCCESS as soon as a child succeeds; FAILURE when a child fails for a reason not in
    ``reasons`` (at once, with that reason), or when every child has failed for a listed reason;
    RUNNING while the current child runs. Memory and priority interrupts as in py_trees.
    """

    def __init__(self, name: str, memory: bool, children, reasons):
        super().__init__(name, memory=memory, children=children)
        self.reasons = tuple(reasons)
        self.reason: str | None = None

    def initialise(self) -> None:
        self.reason = None
        self.feedback_message = ""

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.current_child = self.children[0]
            self.initialise()
        if self.memory:
            index = self.children.index(self.current_child)
            for child in itertools.islice(self.children, None, index):
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
        else:
            index = 0
        previous = self.current_child
        for i, child in enumerate(itertools.islice(self.children, index, None), start=index):
            for node in child.tick():
                yield node
                if node is not child:
                    continue
                if node.status in (Status.RUNNING, Status.SUCCESS):
                    self.current_child = child
                    if previous is None or previous is not child:
                        for later in self.children[i + 1:]:
                            if later.status != Status.INVALID:
                                later.stop(Status.INVALID)
                    self.feedback_message = f"child {i + 1}/{len(self.children)} {node.status.name.lower()}"
                    if node.status == Status.SUCCESS:
                        self.stop(Status.SUCCESS)
                    else:
                        self.status = Status.RUNNING
                    yield self
                    return
                if node.status == Status.FAILURE:
                    why = reason_of(child) or "FAILURE"
                    if why not in self.reasons:
                        self.current_child = child
                        for later in self.children[i + 1:]:
                            if later.status != Status.INVALID:
                                later.stop(Status.INVALID)
                        self.reason = why
                        self.feedback_message = (f"child {i + 1}/{len(self.children)} failed with {why}, "
                                                 f"not one of {', '.join(self.reasons)}: no fallback")
                        self.stop(Status.FAILURE)
                        yield self
                        return
                    self.feedback_message = f"child {i + 1}/{len(self.children)} failed with {why}: falling back"
        self.current_child = self.children[-1]
        self.reason = reason_of(self.children[-1])
        self.feedback_message = f"all {len(self.children)} children failed"
        self.stop(Status.FAILURE)
        yield self


def make_parallel(spec: ParallelSpec, ctx, children):
    if spec.policy == "success_on_all":
        policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=spec.synchronise)
    else:
        policy = py_trees.common.ParallelPolicy.SuccessOnOne()
    return py_trees.composites.Parallel(ctx.name, policy=policy, children=children)
