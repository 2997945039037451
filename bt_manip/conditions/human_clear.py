"""``human_clear``: is every person at least a given distance from the robot?"""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from ..skills.base import Skill
from ..spec.base import NodeSpec


class HumanClearSpec(NodeSpec):
    """Check that nobody is within ``min_distance_m`` of the robot (or what it carries)."""

    min_distance_m: float = Field(0.5, gt=0, le=5.0, description="Smallest distance to a person that counts as clear (m).")


class HumanClear(Skill):
    """The safety monitor's current distance from the nearest person to the robot.

    SUCCESS when nobody is in the scene or the nearest person is at least ``min_distance_m`` away;
    FAILURE with ``HUMAN_NEAR`` when someone is closer. Never RUNNING.
    """

    def poll(self) -> Status:
        monitor = getattr(self.plant, "safety", None)
        d = getattr(monitor, "human_distance_m", None)
        lim = self.spec.min_distance_m
        if d is None:
            self.feedback_message = f"nobody near [limit {lim:.2f} m]"
            return Status.SUCCESS
        if d >= lim:
            self.feedback_message = f"clear [nearest person {d:.3f} m >= {lim:.2f} m]"
            return Status.SUCCESS
        return self.fail("HUMAN_NEAR", f"a person is {d:.3f} m from the robot (< {lim:.2f} m)")
