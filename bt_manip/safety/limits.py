"""Safety limits: the defaults, and the task's ``safety:`` block that may only tighten them.

Every limit has a default that is also its loosest allowed value. A task that asks for a looser
value is rejected at load time with a message naming the limit and the largest (or smallest) value
allowed.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import Field, ValidationInfo, field_validator

from ..spec.base import Spec


@dataclass(frozen=True)
class Limit:
    default: float
    #: 'max': a task may lower it (a speed, a force); 'min': a task may raise it (a distance).
    tighten: str
    unit: str
    doc: str


#: The loosest values a task may use. Sources: ISO 10218-1 (collaborative speed 0.25 m/s), the
#: Panda's rated TCP speed (1.0 m/s), ISO/TS 15066 quasi-static contact forces (hand/arm ~ 65 N+;
#: we default lower, to 50 N).
LIMITS: dict[str, Limit] = {
    "max_tcp_speed_mps": Limit(1.0, "max", "m/s", "TCP speed limit when nobody is near."),
    "max_force_n": Limit(50.0, "max", "N", "Filtered external wrist force above which the arm turns "
                         "compliant; 1.5x this latches an emergency stop."),
    "max_grip_force_n": Limit(40.0, "max", "N", "Largest finger force any skill may command."),
}


def _field(name: str):
    lim = LIMITS[name]
    return Field(lim.default, gt=0, description=f"{lim.doc} Default {lim.default} {lim.unit}; "
                 f"a task may only {'lower' if lim.tighten == 'max' else 'raise'} it.")


class SafetySpec(Spec):
    """The task's ``safety:`` block. Unset values take the defaults."""

    max_tcp_speed_mps: float = _field("max_tcp_speed_mps")
    max_force_n: float = _field("max_force_n")
    max_grip_force_n: float = _field("max_grip_force_n")

    @field_validator("*")
    @classmethod
    def _only_tighten(cls, value: float, info: ValidationInfo) -> float:
        lim = LIMITS.get(info.field_name)
        if lim is None:
            return value
        if lim.tighten == "max" and value > lim.default:
            raise ValueError(
                f"{value} loosens the safety limit {info.field_name}; the largest value allowed is "
                f"{lim.default} {lim.unit}"
            )
        if lim.tighten == "min" and value < lim.default:
            raise ValueError(
                f"{value} loosens the safety limit {info.field_name}; the smallest value allowed is "
                f"{lim.default} {lim.unit}"
            )
        return value

    @property
    def estop_force_n(self) -> float:
        """Filtered wrist force that latches an emergency stop (1.5 x max_force_n, <= 150 N)."""
        return min(1.5 * self.max_force_n, 150.0)
