"""The run and node contexts every behaviour sees: failures, sim clock, blackboard namespace.

A behaviour gets a :class:`NodeContext` at construction (see :mod:`bt_manip.registry` for the
constructor signatures); all nodes of one tree share its :class:`RunContext`. This module sits
below every node module (skills, conditions, control flow, the Safety decorator) and above none of
them: it names the registry, the monitor and the Safety decorator for types only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import py_trees
from py_trees.common import Status

if TYPE_CHECKING:  # pragma: no cover
    from .plant.plant import Plant
    from .registry import Registry
    from .safety.decorator import Safety
    from .safety.monitor import SafetyMonitor
    from .spec.task import TaskSpec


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
    registry: "Registry"
    namespace: str
    clock: SimClock = field(default_factory=SimClock)
    failures: list[FailureRecord] = field(default_factory=list)
    monitor: "SafetyMonitor | None" = None
    safety_nodes: "list[Safety]" = field(default_factory=list)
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
