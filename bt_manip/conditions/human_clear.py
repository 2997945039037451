"""``human_clear``: is every person at least a given distance from the robot (for long enough)?"""

from __future__ import annotations

from typing import ClassVar

from py_trees.common import Status
from pydantic import Field, model_validator

from ..skills.base import Skill
from ..spec.base import NodeSpec


class HumanClearSpec(NodeSpec):
    """Check that nobody is within ``min_distance_m`` of the robot (or what it carries); with
    ``for_s``, wait until nobody has been that close for ``for_s`` s of sim time."""

    min_distance_m: float = Field(0.5, gt=0, le=5.0, description="Smallest distance to a person that counts as clear (m).")
    for_s: float = Field(0.0, ge=0, le=600,
                         description="Sim time (s) the person must stay clear before SUCCESS; 0: a condition "
                                     "judged on the current measurement (never RUNNING).")
    timeout_s: float = Field(60.0, gt=0, le=3600,
                             description="With for_s > 0: sim time (s) to wait before failing with HUMAN_NEAR.")

    @model_validator(mode="after")
    def _timeout(self) -> "HumanClearSpec":
        if self.for_s > 0 and self.timeout_s < self.for_s:
            raise ValueError(f"timeout_s {self.timeout_s} s is shorter than for_s {self.for_s} s: "
                             "the wait could never succeed")
        return self


def measured_distance(plant) -> tuple[bool, float | None]:
    """(measured, distance): whether the safety monitor has measured the separation yet, and the
    nearest person's distance (m; None when nobody is within its sensing range)."""
    monitor = getattr(plant, "safety", None)
    if monitor is None:
        return False, None
    measured = bool(getattr(monitor, "separation_measured", False)) or getattr(monitor, "steps", 0) > 0
    return measured, getattr(monitor, "human_distance_m", None)


class HumanClear(Skill):
    """The safety monitor's distance from the nearest person to the robot.

    With ``for_s`` 0 (a condition, never RUNNING): SUCCESS when the monitor has measured the
    distance and nobody is within ``min_distance_m`` (nobody within its sensing range counts as
    clear); FAILURE with ``HUMAN_NEAR`` when someone is closer, ``NOT_MEASURED`` when the monitor
    has not measured the distance yet (no safety monitor on the plant).

    With ``for_s`` > 0 (a wait): SUCCESS once nobody has been within ``min_distance_m`` for
    ``for_s`` s of sim time in a row, counted from the first tick; RUNNING while a person is near
    or the clear time is still shorter; FAILURE with ``HUMAN_NEAR`` when ``timeout_s`` of sim time
    have passed first (``NOT_MEASURED`` as above). The distance is read once per tick.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("HUMAN_NEAR", "NOT_MEASURED")

    def start(self) -> None:
        self.t0 = self.now()
        self.clear_since: float | None = None

    def _judge(self) -> tuple[str, float | None]:
        """'unmeasured', 'clear' or 'near', and the distance."""
        measured, d = measured_distance(self.plant)
        if not measured:
            return "unmeasured", d
        if d is None or d >= self.spec.min_distance_m:
            return "clear", d
        return "near", d

    def poll(self) -> Status:
        lim = self.spec.min_distance_m
        state, d = self._judge()
        if state == "unmeasured":
            return self.fail("NOT_MEASURED", "the safety monitor has not measured the distance to people yet")
        shown = "nobody within sensing range" if d is None else f"nearest person {d:.3f} m"
        if self.spec.for_s <= 0:
            if state == "clear":
                self.feedback_message = (f"nobody near [limit {lim:.2f} m]" if d is None
                                         else f"clear [{shown} >= {lim:.2f} m]")
                return Status.SUCCESS
            return self.fail("HUMAN_NEAR", f"a person is {d:.3f} m from the robot (< {lim:.2f} m)")
        now = self.now()
        if state == "clear":
            if self.clear_since is None:
                self.clear_since = now
            held = now - self.clear_since
            if held >= self.spec.for_s - 1e-9:
                self.feedback_message = f"clear for {held:.2f}/{self.spec.for_s:.2f} s [{shown}, limit {lim:.2f} m]"
                return Status.SUCCESS
        else:
            self.clear_since = None
            held = 0.0
        waited = now - self.t0
        if waited >= self.spec.timeout_s:
            return self.fail("HUMAN_NEAR", f"not clear for {self.spec.for_s:.2f} s within {self.spec.timeout_s:.1f} s "
                                           f"of waiting ({shown}, limit {lim:.2f} m)")
        self.feedback_message = (f"waiting: clear for {held:.2f}/{self.spec.for_s:.2f} s [{shown}, limit "
                                 f"{lim:.2f} m; waited {waited:.1f}/{self.spec.timeout_s:.0f} s]")
        return Status.RUNNING
