"""Safety limits: the defaults, and the task's ``safety:`` block that may only tighten them.

Every limit has a default that is also its loosest allowed value. A task that asks for a looser
value is rejected at load time with a message naming the limit and the largest (or smallest) value
allowed. The other settings of the block (the separation mode, the impedance preset, the patience
with a person who blocks the robot) choose a behaviour, not a bound, and any valid value is allowed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from ..spec.base import Spec


@dataclass(frozen=True)
class Limit:
    default: float
    #: 'max': a task may lower it (a speed, a force); 'min': a task may raise it (a distance).
    tighten: str
    unit: str
    doc: str


#: Absolute ceilings that hold whatever the configuration: ISO/TS 15066 quasi-static contact
#: (hand/arm, ~65 N and more) and transient contact (we cap at 150 N).
QUASI_STATIC_CEILING_N = 65.0
TRANSIENT_CEILING_N = 150.0
#: Translational stiffness range (N/m) of the impedance law, per axis.
STIFFNESS_RANGE_NPM = (10.0, 2000.0)

#: The loosest values a task may use. Sources: ISO 10218-1 (collaborative speed 0.25 m/s), the
#: Panda's rated TCP speed (1.0 m/s), ISO/TS 15066 quasi-static contact forces (hand/arm ~ 65 N+;
#: we default lower, to 50 N), ISO 13855 (approach speed of a person 1.6 m/s; intrusion distance
#: C = 8 (d - 14 mm) for a 40 mm detection capability, 0.208 m).
LIMITS: dict[str, Limit] = {
    "max_tcp_speed_mps": Limit(1.0, "max", "m/s", "TCP speed limit when nobody is near."),
    "max_force_n": Limit(50.0, "max", "N", "Filtered external wrist force (held object's weight "
                         "removed) above which the arm turns compliant; 1.5x this latches an "
                         "emergency stop."),
    "max_grip_force_n": Limit(40.0, "max", "N", "Largest finger force any skill may command."),
    "collaborative_speed_mps": Limit(0.25, "max", "m/s", "TCP speed cap while a person is within "
                                     "full_speed_distance_m (ISO 10218-1)."),
    "full_speed_distance_m": Limit(2.0, "min", "m", "Full speed only when every person is at least "
                                   "this far from the robot and what it carries."),
    "protective_stop_distance_m": Limit(0.3, "min", "m", "Closer than this the arm stops, and "
                                        "resumes by itself once the person is back beyond it."),
    "estop_distance_m": Limit(0.1, "min", "m", "Closer than this a latched emergency stop (except "
                              "while a handover holds the arm still)."),
    "human_speed_mps": Limit(1.6, "min", "m/s", "Assumed approach speed of a person (ISO 13855), "
                             "for the look-ahead and the ISO/TS 15066 separation distance."),
    "intrusion_distance_m": Limit(0.208, "min", "m", "ISO/TS 15066 C: reach of a body part "
                                  "toward the hazard before it is detected (iso_ts_15066 mode)."),
    "human_uncertainty_m": Limit(0.10, "min", "m", "ISO/TS 15066 Z_d: position uncertainty of the "
                                 "person (iso_ts_15066 mode)."),
    "robot_uncertainty_m": Limit(0.02, "min", "m", "ISO/TS 15066 Z_r: position uncertainty of the "
                                 "robot, tracking error and compliance (iso_ts_15066 mode)."),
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
    collaborative_speed_mps: float = _field("collaborative_speed_mps")
    full_speed_distance_m: float = _field("full_speed_distance_m")
    protective_stop_distance_m: float = _field("protective_stop_distance_m")
    estop_distance_m: float = _field("estop_distance_m")
    human_speed_mps: float = _field("human_speed_mps")
    intrusion_distance_m: float = _field("intrusion_distance_m")
    human_uncertainty_m: float = _field("human_uncertainty_m")
    robot_uncertainty_m: float = _field("robot_uncertainty_m")
    separation: Literal["linear", "iso_ts_15066"] = Field(
        "linear", description="Speed & separation law: 'linear' (the default law), or "
        "'iso_ts_15066', which also keeps the ISO/TS 15066 protective separation distance "
        "S_p = S_h + S_r + S_s + C + Z_d + Z_r (never looser than 'linear').")
    human_patience_s: float = Field(
        30.0, gt=0, le=3600, description="A protective stop lasting longer than this fails the "
        "running motion with HUMAN_BLOCKING (a person too close) or BLOCKED (the arm yielding to a "
        "force above the force limit all that time) (s).")
    impedance: Literal["compliant", "stiff"] = Field(
        "compliant", description="Impedance preset used when the force limit makes the arm yield.")
    impedance_stiffness_npm: tuple[float, float, float] | None = Field(
        None, description="Per-axis stiffness (N/m, world x y z) overriding the preset; each "
        "within 10..2000 N/m.")

    @field_validator(*LIMITS)
    @classmethod
    def _only_tighten(cls, value: float, info: ValidationInfo) -> float:
        lim = LIMITS[info.field_name]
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

    @field_validator("impedance_stiffness_npm")
    @classmethod
    def _stiffness_range(cls, value):
        if value is None:
            return value
        lo, hi = STIFFNESS_RANGE_NPM
        bad = [f"{axis} {k:g} N/m" for axis, k in zip("xyz", value) if not lo <= k <= hi]
        if bad:
            raise ValueError(f"stiffness out of range along {', '.join(bad)}; each must be within "
                             f"{lo:g}..{hi:g} N/m")
        return value

    @model_validator(mode="after")
    def _ordered_distances(self) -> "SafetySpec":
        if not self.estop_distance_m < self.protective_stop_distance_m < self.full_speed_distance_m:
            raise ValueError(
                "distances must satisfy estop_distance_m < protective_stop_distance_m < "
                f"full_speed_distance_m (got {self.estop_distance_m} < {self.protective_stop_distance_m} "
                f"< {self.full_speed_distance_m})")
        return self

    @property
    def compliance_force_n(self) -> float:
        """Filtered external force above which the arm yields (max_force_n, <= 65 N)."""
        return min(self.max_force_n, QUASI_STATIC_CEILING_N)

    @property
    def estop_force_n(self) -> float:
        """Filtered wrist force that latches an emergency stop (1.5 x max_force_n, <= 150 N)."""
        return min(1.5 * self.compliance_force_n, TRANSIENT_CEILING_N)
