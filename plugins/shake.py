"""``shake``: shake the held object back and forth along an axis, relative to where the hand is.

An example plugin of a motion skill: :meth:`plan` builds straight-line phases from the arm's
present commanded pose (``plant.arm.cmd_pos``), not absolute coordinates; :meth:`check_reachable`
refuses before anything moves; :meth:`check_during` and :meth:`on_phase_done` watch the grasp; and
:meth:`on_finished` writes the final feedback. A phase that cannot go as fast as it asks (a short
stroke, the task's speed limit, a person near) says so in the feedback and the report. See
docs/plugins.md.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from py_trees.common import Status
from pydantic import Field

from bt_manip import NodeSpec
from bt_manip.skills.motion import MotionSkill
from bt_manip.spec.base import BBReadOf

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


class ShakeSpec(NodeSpec):
    """Move the hand ``amplitude_m`` either way of where it is along ``axis``, ``cycles`` times."""

    grasp: BBReadOf("Grasp") = Field(..., description="Blackboard key of the grasp the object is held with "
                                     "(approach.chosen): the object that must stay in the hand.")
    axis: Literal["x", "y", "z"] = Field("y", description="World axis to shake along.")
    amplitude_m: float = Field(0.03, gt=0, le=0.15, description="Distance either way of the start (m).")
    cycles: int = Field(2, ge=1, le=10, description="Back-and-forth cycles.")
    speed_mps: float = Field(0.2, gt=0, le=1.0, description="Speed asked for each stroke (m/s).")


class Shake(MotionSkill):
    """Out to +amplitude, then -amplitude and back, ``cycles`` times, then back to the start.

    SUCCESS when the hand is back where it started with the object still between the fingers;
    FAILURE with ``NOT_HELD`` when nothing is held at the start, ``SLIPPED`` when the object leaves
    the fingers during a stroke, ``IK_UNREACHABLE`` when either end is out of reach (nothing moves),
    ``TRACKING`` when the arm cannot follow; RUNNING while shaking.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NOT_HELD", "SLIPPED", "IK_UNREACHABLE", "TRACKING")

    def plan(self) -> None:
        s = self.spec
        self.grasp = self.read("grasp")
        self.held = self.plant.grasped_body()
        if self.held is None:
            self.refuse("NOT_HELD", f"nothing between the fingers to shake (grasp of {self.grasp.object})")
            return
        arm = self.plant.arm
        start, orn = arm.cmd_pos.copy(), arm.cmd_orn.copy()  # where the hand is commanded to be now
        u = np.array(AXES[s.axis])
        ends = {"+": start + s.amplitude_m * u, "-": start - s.amplitude_m * u}
        for sign, p_ in ends.items():
            if not self.check_reachable(f"shake end {sign}{s.amplitude_m:.2f} m along {s.axis}", p_, orn):
                return
        for k in range(s.cycles):
            self.phases.append((f"stroke + {k + 1}/{s.cycles}", ends["+"], orn, s.speed_mps))
            self.phases.append((f"stroke - {k + 1}/{s.cycles}", ends["-"], orn, s.speed_mps))
        self.phases.append(("back to start", start, orn, s.speed_mps))
        self.strokes = 0

    def check_during(self, label: str):
        if self.plant.grasped_body() != self.held:
            return self.fail("SLIPPED", f"{self.plant.body_name(self.held)} left the fingers during {label}")
        return None

    def on_phase_done(self, label: str):
        self.strokes += label.startswith("stroke")
        return self.check_during(label)

    def on_finished(self) -> Status:
        s = self.spec
        self.feedback_message = (f"shook {self.plant.body_name(self.held)} [{self.strokes} strokes of "
                                 f"{2 * s.amplitude_m:.3f} m along {s.axis}]")
        return Status.SUCCESS


def register(registry) -> None:
    """Add ``shake`` (a motion node: the builder wraps it in a Safety decorator)."""
    registry.register("shake", ShakeSpec, Shake, motion=True)
