"""``for_each``: run a child once per item of a blackboard list (py_trees ``ForEach``)."""

from __future__ import annotations

from typing import ClassVar

import py_trees
from py_trees.common import Status
from pydantic import Field

from ..spec.base import BBRead, BBWrite, DecoratorSpec


class ForEachSpec(DecoratorSpec):
    """Run ``child`` for each item of the list in ``items``, writing the item to ``item`` first.

    SUCCESS when the child has succeeded for every item (at once for an empty list); FAILURE as
    soon as the child fails for one item (with its reason; later items are not run), or with
    ``NOT_A_LIST`` when ``items`` holds no list; RUNNING while the child runs and between items.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NOT_A_LIST",)

    items: BBRead = Field(..., description="Blackboard key holding the list.")
    item: BBWrite = Field(..., description="Blackboard key that receives the current item.")

    def cross_check(self, task):
        key = self.bb_reads()["items"]
        if key in task.initial and key not in task.writers and not isinstance(task.initial[key], list):
            return [("items", f"the task's blackboard sets '{self.items}' to {task.initial[key]!r}, not a list")]
        return []


class ForEach(py_trees.decorators.ForEach):
    """py_trees' ForEach with our blackboard keys, an empty list handled, and feedback with numbers.

    py_trees 2.6 ticks the child once even for an empty list; here an empty list is SUCCESS without
    ticking the child.
    """

    def __init__(self, name: str, child, source_key: str, target_key: str, ctx):
        super().__init__(name, child, source_key, target_key)
        self.ctx = ctx
        self.reason: str | None = None
        self.total = 0
        self.index = 0

    def initialise(self) -> None:
        self.reason = None
        value = self.blackboard.get(self.source_key) if self.blackboard.exists(self.source_key) else None
        self._iterator, self._current_item = None, None
        self.total, self.index = 0, 0
        if not isinstance(value, (list, tuple)):
            self.reason = "NOT_A_LIST"
            return
        self.total = len(value)
        self._iterator = iter(list(value))
        self._advance_item()

    def _advance_item(self) -> bool:
        try:
            self._current_item = next(self._iterator)
        except StopIteration:
            self._iterator = None
            return False
        self.index += 1
        self.blackboard.set(self.target_key, self._current_item)
        return True

    def tick(self):
        """Decorator.tick, except that an empty (or missing) list finishes without a child tick."""
        if self.status != Status.RUNNING:
            self.initialise()
            if self._iterator is None:
                if self.reason:
                    msg = f"'{self.source_key}' does not hold a list"
                    self.feedback_message = f"NOT_A_LIST: {msg}"
                    self.ctx.record_failure(self, "NOT_A_LIST", msg)
                    self.stop(Status.FAILURE)
                else:
                    self.feedback_message = "no items [0/0]"
                    self.stop(Status.SUCCESS)
                yield self
                return
        yield from self.decorated.tick()
        new_status = self.update()
        if new_status != Status.RUNNING:
            self.stop(new_status)
        self.status = new_status
        yield self

    def update(self) -> Status:
        child = self.decorated.status
        if child == Status.SUCCESS:
            if self._advance_item():
                self.feedback_message = f"item {self.index}/{self.total}"
                return Status.RUNNING
            self.feedback_message = f"done [{self.total}/{self.total} items]"
            return Status.SUCCESS
        if child == Status.FAILURE:
            self.feedback_message = f"item {self.index}/{self.total} failed"
            return Status.FAILURE
        self.feedback_message = f"item {self.index}/{self.total} running"
        return child

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._iterator = None
            self._current_item = None


def make_for_each(spec: ForEachSpec, ctx, child):
    reads, writes = spec.bb_reads(), spec.bb_writes()
    node = ForEach(ctx.name, child, ctx.bb_key(reads["items"]), ctx.bb_key(writes["item"]), ctx)
    return node

