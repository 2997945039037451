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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import Status

from .registry import Registry, default_registry
from .safety.decorator import Safety
from .safety.monitor import SafetyMonitor
from .spec.base import NodeSpec

if TYPE_CHECKING:  # pragma: no cover
    from .plant.plant import Plant
    from .spec.task import TaskSpec

_tree_ids = itertools.count(1)


@dataclass
class FailureRecord:
    node: str  # the node's path in the tree
    kind: str
    reason: str
    message: str
    sim_time_s: float

    def to_dict(self) -> dict:
        return {"node": self.node, "kind": self.kind, "reason": self.reason, "message": self.message,
                "sim_time_s": round(self.sim_time_s, 4)}


class SimClock:
    """Sim time for the tree. With a plant it is the plant's clock; without, the runner advances it.

    :meth:`active_now` is sim time minus the time the arm spent in protective stops: timeouts of
    skills and of the ``timeout`` decorator use it, so waiting for a person does not use them up.
    """

    def __init__(self, plant: "Plant | None" = None):
        self.plant = plant
        self._t = 0.0

    def now(self) -> float:
        return self.plant.sim_time if self.plant is not None else self._t

    def active_now(self) -> float:
        monitor = getattr(self.plant, "safety", None)
        paused = monitor.protective_stop_time_s if monitor is not None else 0.0
        return self.now() - paused

    def advance(self, dt: float) -> None:
        self._t += dt


@dataclass
class RunContext:
    """State shared by all nodes of one tree: blackboard namespace, failures, safety limits."""

    task: "TaskSpec"
    registry: Registry
    namespace: str
    clock: SimClock = field(default_factory=SimClock)
    failures: list[FailureRecord] = field(default_factory=list)
    monitor: SafetyMonitor | None = None
    safety_nodes: list[Safety] = field(default_factory=list)
    motion_nodes: list[py_trees.behaviour.Behaviour] = field(default_factory=list)

    def acknowledge_estop(self, by: str = "api") -> bool:
        """The operator's reset of a latched emergency stop, between ticks (see
        :meth:`SafetyMonitor.acknowledge_estop`); True when no stop is latched afterwards."""
        if self.monitor is None:
            return True
        return self.monitor.acknowledge_estop(by)


@dataclass
class NodeContext:
    """What a behaviour learns about itself at construction: identity, and the run's shared state."""

    kind: str
    name: str
    path: str
    motion: bool
    run: RunContext

    @property
    def safety(self):
        return self.run.task.safety

    def bb_key(self, key: str) -> str:
        """Absolute blackboard name of a task-level key."""
        return f"{self.run.namespace}/{key}"

    def record_failure(self, node: py_trees.behaviour.Behaviour, reason: str, message: str) -> None:
        self.run.failures.append(FailureRecord(self.path, self.kind, reason, message, self.run.clock.now()))


def reason_of(behaviour: py_trees.behaviour.Behaviour) -> str | None:
    """The failure reason of a node: its own, or that of the child that made it fail."""
    own = getattr(behaviour, "reason", None)
    if own:
        return own
    failed = [c for c in behaviour.children if c.status == Status.FAILURE]
    if failed:
        return reason_of(failed[-1])
    return None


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
        _install_tick_handlers(tree, run)
    kwargs: dict[str, Any] = {"plant": plant, "clock": run.clock, "monitor": run.monitor}
    for node in tree.root.iterate():
        node.setup(**kwargs)


def _install_tick_handlers(tree: py_trees.trees.BehaviourTree, run: RunContext) -> None:
    from .safety.reset import ResetEstop

    monitor = run.monitor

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
