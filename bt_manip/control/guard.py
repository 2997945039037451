"""``guard``: run a child only while a condition holds, re-checked every tick.

The py_trees EternalGuard semantics, built the way py_trees' own eternal-guard demo does it: a
sequence without memory whose first child is the condition. The condition is a node (``check``,
``human_clear``, ``object_in_gripper``, an ``inverter`` of one, ...) and shows in tree views.
"""

from __future__ import annotations

from typing import ClassVar

import py_trees
from py_trees.common import Status
from pydantic import Field

from ..spec.base import NodeSpec


class GuardSpec(NodeSpec):
    """Tick ``condition`` before every tick of ``child``; halt the child when it fails.

    SUCCESS when the child succeeds (the condition held on every tick); FAILURE as soon as the
    condition fails (the running child is halted; the reason is the condition's) or when the child
    fails; RUNNING while the child runs and the condition holds.
    """

    category: ClassVar[str] = "composite"
    node_fields: ClassVar[tuple[str, ...]] = ("condition", "child")

    condition: NodeSpec = Field(..., description="A condition node, ticked before the child on every tick.")
    child: NodeSpec = Field(..., description="The guarded node.")

    def cross_check(self, task):
        reg = task.registry
        if reg is None:
            return []
        for node in self.condition.walk():
            if node.kind == "running":
                return [("condition", "the condition 'running' never finishes: the guard would never tick its "
                                      "child; use a condition that succeeds or fails (check, human_clear, "
                                      "object_in_gripper, success)")]
            nt = reg.get(node.kind)
            if nt is not None and nt.motion:
                return [("condition", f"the condition of a guard must not move the robot ('{node.kind}' at "
                                      f"{node.src} is a motion node)")]
        return []


class Guard(py_trees.composites.Sequence):
    """A reactive sequence [condition, child]: the condition is re-ticked on every tick.

    SUCCESS when the child succeeds; FAILURE when the condition fails (the child is halted with
    INVALID) or the child fails; RUNNING while the child runs.
    """

    def __init__(self, name: str, children):
        super().__init__(name, memory=False, children=children)

    def tick(self):
        for node in super().tick():
            if node is self:
                cond, child = self.children
                if cond.status == Status.FAILURE:
                    self.feedback_message = "condition failed: child halted" if child.status == Status.INVALID \
                        else "condition failed"
                elif self.status == Status.RUNNING:
                    self.feedback_message = "condition holds, child running"
                else:
                    self.feedback_message = f"child {child.status.name.lower()}"
            yield node


def make_guard(spec: GuardSpec, ctx, children):
    return Guard(ctx.name, children)
