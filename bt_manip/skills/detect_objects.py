"""``detect_objects``: every object the camera sees (or those of given categories), as a list."""

from __future__ import annotations

import math
from typing import ClassVar, Literal

from py_trees.common import Status
from pydantic import Field

from ..spec.base import BBWriteOf, NodeSpec
from ..types import ObjectEstimate
from .base import Skill
from .detect_object import PICKABLE

Category = Literal["cup", "bottle", "can", "cylinder", "box", "mug", "tray", "object"]


class DetectObjectsSpec(NodeSpec):
    """Find every object in view of ``categories`` (every pickable one when omitted) and write
    them as a list of ObjectEstimate, for ``for_each``."""

    categories: tuple[Category, ...] | None = Field(
        None, min_length=1, description="Categories to report (cup, bottle, can, cylinder, box, mug, tray, "
        "object); every pickable category (all but containers) when omitted.")
    output: BBWriteOf("list[ObjectEstimate]") = Field(..., description="Blackboard key that receives the list.")
    outside_containers: bool = Field(False, description="Leave out objects that stand inside a container "
                                     "(already put away).")
    order: Literal["nearest", "name", "left_to_right"] = Field(
        "nearest", description="Order of the list: nearest to the robot base first, by name, or by world y "
        "from the robot's left (+y) to its right.")
    min_count: int = Field(0, ge=0, le=100, description="Fail with NO_OBJECT when fewer objects are found.")
    max_uncertainty_m: float = Field(0.01, gt=0, le=0.1, description="Estimates less certain than this "
                                     "(horizontal position, m) are left out of the list; containers are kept "
                                     "(a tray is often cut by the image border; plan_place reads its floor).")


class DetectObjects(Skill):
    """Render one RGB-D frame, fit every object of the categories, write the list.

    SUCCESS with the list written to ``output`` (possibly empty) when at least ``min_count`` objects
    are found with an uncertainty within ``max_uncertainty_m`` (the ones left out are named in the
    feedback); FAILURE with ``NO_OBJECT`` when fewer are found. Never RUNNING: one frame within the
    tick.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NO_OBJECT",)

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        from ..perception import detector  # noqa: F401  (imported before the run, not in the first tick)

    def poll(self) -> Status:
        from ..perception.detector import detect_all, inside

        s = self.spec
        cats = set(s.categories) if s.categories else set(PICKABLE)
        frame = self.plant.capture()
        found = detect_all(frame)
        containers = [e for e in found if e.shape == "container"]
        picked: list[ObjectEstimate] = []
        unsure, stowed = [], []
        for e in found:
            if e.category not in cats:
                continue
            if s.outside_containers and e.shape != "container" and any(inside(e, c) for c in containers):
                stowed.append(e.name)
                continue
            if e.uncertainty_m > s.max_uncertainty_m and e.shape != "container":
                unsure.append(f"{e.name} {e.uncertainty_m * 1000:.3g} mm")
                continue
            picked.append(e)
        if s.order == "nearest":  # to the robot base, which stands at the world origin
            picked.sort(key=lambda e: (math.hypot(e.position_m[0], e.position_m[1]), e.name))
        elif s.order == "name":
            picked.sort(key=lambda e: e.name)
        else:
            picked.sort(key=lambda e: (-e.position_m[1], e.name))
        notes = []
        if unsure:
            notes.append(f"left out, too uncertain: {', '.join(unsure)}")
        if stowed:
            notes.append(f"in containers: {', '.join(stowed)}")
        extra = f"; {'; '.join(notes)}" if notes else ""
        names = ", ".join(f"{e.name} ({e.category})" for e in picked) or "none"
        if len(picked) < s.min_count:
            return self.fail("NO_OBJECT", f"{len(picked)} of at least {s.min_count} objects found "
                             f"[{names}{extra}]")
        self.write("output", picked)
        self.feedback_message = f"found {len(picked)} [{names}{extra}]"
        return Status.SUCCESS
