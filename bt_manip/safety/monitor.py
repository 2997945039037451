"""The safety monitor: runs at every physics step, enforces the limits the Safety decorators arm.

It caps the TCP speed the arm controller may command, watches the filtered wrist force, and latches
an emergency stop (the arm holds position, stop category 2) when a limit is crossed. Events carry
their cause, the measured value, the limit, the sim time and the node that was active.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from .limits import SafetySpec

if TYPE_CHECKING:  # pragma: no cover
    from ..plant.plant import Plant


@dataclass
class SafetyEvent:
    kind: str  # 'estop', 'protective_stop', 'compliance', ...
    cause: str  # 'force', 'speed', 'human_distance', 'collision', ...
    value: float
    limit: float
    sim_time_s: float
    node: str | None
    detail: str = ""

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        node = f" in {self.node}" if self.node else ""
        extra = f" ({self.detail})" if self.detail else ""
        return (f"{self.kind}: {self.cause} {self.value:.3g} over limit {self.limit:.3g} at "
                f"t={self.sim_time_s:.3f} s{node}{extra}")


class SafetyMonitor:
    """Per-step limit enforcement for one plant. Install with :meth:`attach`."""

    def __init__(self, limits: SafetySpec):
        self.limits = limits
        self.estop: SafetyEvent | None = None
        self.events: list[SafetyEvent] = []
        self.max_tcp_speed_mps = 0.0
        self.peak_force_n = 0.0
        self.min_human_distance_m: float | None = None
        #: Current distance (m) from the nearest person to the robot; None when nobody is there.
        self.human_distance_m: float | None = None
        #: True while the handover skill holds the arm still and waits for the person's pull.
        self.handover_hold = False
        #: Sim seconds spent in protective stops so far (excluded from skill timeouts).
        self.protective_stop_time_s = 0.0
        #: Name of the motion node whose Safety wrapper is active, for events.
        self.active_node: str | None = None
        self.plant: "Plant | None" = None

    def attach(self, plant: "Plant") -> "SafetyMonitor":
        self.plant = plant
        plant.step_hooks.insert(0, self)
        plant.arm.speed_cap_mps = min(plant.arm.speed_cap_mps, self.limits.max_tcp_speed_mps)
        plant.safety = self
        return self

    @property
    def estopped(self) -> bool:
        return self.estop is not None

    def latch(self, cause: str, value: float, limit: float, detail: str = "") -> None:
        if self.estop is not None:
            return
        plant = self.plant
        ev = SafetyEvent("estop", cause, float(value), float(limit), plant.sim_time, self.active_node, detail)
        self.estop = ev
        self.events.append(ev)
        plant.arm.halt()

    def __call__(self, plant: "Plant") -> None:
        arm = plant.arm
        speed = float(np.linalg.norm(arm.tcp_velocity()))
        self.max_tcp_speed_mps = max(self.max_tcp_speed_mps, speed)
        force = plant.wrist.force_n
        self.peak_force_n = max(self.peak_force_n, force)
        if self.estop is not None:
            return
        arm.speed_cap_mps = self.limits.max_tcp_speed_mps
        if force > self.limits.estop_force_n:
            self.latch("force", force, self.limits.estop_force_n, "filtered wrist force")

    def report(self) -> dict:
        return {
            "estop": self.estop is not None,
            "events": [e.to_dict() for e in self.events],
            "max_tcp_speed_mps": round(self.max_tcp_speed_mps, 4),
            "peak_force_n": round(self.peak_force_n, 3),
            "min_human_distance_m": self.min_human_distance_m,
        }
