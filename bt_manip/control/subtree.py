"""The node a subtree use becomes: a pass-through that names the use in tree views and logs."""

from __future__ import annotations

import py_trees
from py_trees.common import Status


class Subtree(py_trees.decorators.PassThrough):
    """One use of a task-defined subtree (the subtree's tree is its child).

    SUCCESS, FAILURE (with the child's reason) and RUNNING exactly as the child.
    """

    def __init__(self, name: str, child, subtree: str, args: dict):
        super().__init__(name=name, child=child)
        self.subtree = subtree
        self.args = dict(args)

    def update(self) -> Status:
        status = self.decorated.status
        shown = ", ".join(f"{k}={v}" for k, v in self.args.items())
        self.feedback_message = f"{self.subtree}({shown}) {status.name.lower()}"
        return status


def make_subtree(spec, ctx, child):
    node = Subtree(ctx.name, child, spec.subtree, spec.args)
    node.bt_subtree = spec.subtree  # type: ignore[attr-defined]
    return node
