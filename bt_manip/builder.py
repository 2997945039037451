"""Spec -> py_trees tree.

The one place that wraps every motion leaf in a :class:`~bt_manip.safety.decorator.Safety`
decorator and registers blackboard keys. Nothing in a task file can remove a Safety wrapper: the
builder decides from the registry's ``motion`` flag and from the behaviour's class (a
:class:`~bt_manip.skills.motion.MotionSkill` is a motion whatever its registration says), not from
the task. What the builder misses the plant catches: the arm refuses motor commands from outside
a Safety wrapper (see :meth:`SafetyMonitor._command_gate`).

On a plant, the tree gets two tick handlers: the monitor knows when a tick is under way (no
emergency stop can be reset from inside one), and once an emergency stop is latched the tree ends
after the tick (FAILURE, reason ``ESTOP``) unless a ``reset_estop`` leaf is running, waiting for
the operator's reset.
"""

from __future__ import annotations

import copy
import itertools
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import Status

from .builtin import default_registry
from .context import FailureRecord, NodeContext, RunContext, SimClock
from .registry import Registry
from .safety.decorator import Safety
from .safety.monitor import SafetyMonitor
from .skills.reset_estop import ResetEstop
from .spec.base import NodeSpec

if TYPE_CHECKING:  # pragma: no cover
    from .plant.plant import Plant
    from .spec.task import TaskSpec

_tree_ids = itertools.count(1)


def _is_motion_class(behaviour: Any) -> bool:
    from .skills.motion import MotionSkill

    return isinstance(behaviour, type) and issubclass(behaviour, MotionSkill)


class Builder:
    def __init__(self, task: "TaskSpec", registry: Registry):
        self.task = task
        self.registry = registry
        self.run = RunContext(task, registry, f"/bt{next(_tree_ids)}")

    def build(self, spec: NodeSpec) -> py_trees.behaviour.Behaviour:
        nt = self.registry.get(spec.kind)
        if nt is None:  # the loader checks kinds; a hand-made spec may not have
            raise KeyError(f"unknown node kind '{spec.kind}'")
        name = spec.name or spec.kind
        motion = bool(nt.motion) or _is_motion_class(nt.behaviour)
        ctx = NodeContext(spec.kind, name, spec.path or spec.kind, motion, self.run)
        if nt.category == "composite":
            node = nt.behaviour(spec, ctx, [self.build(c) for c in spec.children_specs()])
        elif nt.category == "decorator":
            node = nt.behaviour(spec, ctx, self.build(spec.children_specs()[0]))
        else:
            node = nt.behaviour(spec, ctx)
        node.bt_path = ctx.path  # type: ignore[attr-defined]
        node.bt_kind = spec.kind  # type: ignore[attr-defined]
        node.bt_motion = motion  # type: ignore[attr-defined]
        if motion:
            self.run.motion_nodes.append(node)
            guard = Safety(node, ctx)
            guard.bt_path = ctx.path + ".safety"  # type: ignore[attr-defined]
            guard.bt_kind = "safety"  # type: ignore[attr-defined]
            guard.bt_motion = False  # type: ignore[attr-defined]
            self.run.safety_nodes.append(guard)
            return guard
        return node


def build_tree(
    spec: "TaskSpec", plant: "Plant | None" = None, registry: Registry | None = None
) -> py_trees.trees.BehaviourTree:
    """Build the behaviour tree of a loaded task. With a plant, also set it up on that plant.

    The returned tree carries ``tree.bt_run`` (:class:`RunContext`): failures, clock, monitor.
    """
    registry = registry or spec.registry or default_registry()
    b = Builder(spec, registry)
    for key, value in spec.blackboard.items():  # the task's initial blackboard values
        py_trees.blackboard.Blackboard.set(f"{b.run.namespace}/{key}", copy.deepcopy(value))
    root = b.build(spec.tree)
    tree = py_trees.trees.BehaviourTree(root)
    tree.bt_run = b.run  # type: ignore[attr-defined]
    if plant is not None:
        setup_tree(tree, plant)
    return tree


def setup_tree(tree: py_trees.trees.BehaviourTree, plant: "Plant | None" = None) -> None:
    """Connect every node to the plant (or to a bare sim clock when there is no plant)."""
    run: RunContext = tree.bt_run  # type: ignore[attr-defined]
    run.clock = SimClock(plant)
    if plant is not None:
        run.monitor = SafetyMonitor(run.task.safety).attach(plant)
        _install_tick_handlers(tree, run, run.monitor)
    kwargs: dict[str, Any] = {"plant": plant, "clock": run.clock, "monitor": run.monitor}
    for node in tree.root.iterate():
        node.setup(**kwargs)


def _install_tick_handlers(tree: py_trees.trees.BehaviourTree, run: RunContext, monitor: SafetyMonitor) -> None:

    def before(_tree) -> None:
        monitor.tick_in_progress = True

    def after(t) -> None:
        monitor.tick_in_progress = False
        root = t.root
        if monitor.estop is None or root.status != Status.RUNNING:
            return
        if any(isinstance(n, ResetEstop) and n.status == Status.RUNNING for n in root.iterate()):
            return  # the task waits for the operator's reset
        # An emergency stop ends the run: no motion may go on, and nothing else waits for a reset.
        for child in root.children:
            if child.status == Status.RUNNING:
                child.stop(Status.INVALID)
        root.stop(Status.FAILURE)
        root.reason = "ESTOP"  # type: ignore[attr-defined]
        run.failures.append(FailureRecord(getattr(root, "bt_path", "tree"), "estop", "ESTOP",
                                          f"the tree ended: {monitor.estop}", run.clock.now()))

    tree.add_pre_tick_handler(before)
    tree.add_post_tick_handler(after)
