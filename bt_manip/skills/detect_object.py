"""``detect_object``: find an object with the RGB-D camera and write its pose and size."""

from __future__ import annotations

from typing import Literal

from py_trees.common import Status
from pydantic import Field, model_validator

from ..errors import did_you_mean
from ..plant.scene import CATEGORY_MODELS
from ..spec.base import BBWriteOf, NodeSpec
from .base import Skill
from .types import ObjectEstimate

PICKABLE = sorted(c for c, m in CATEGORY_MODELS.items() if m != "container")


class DetectObjectSpec(NodeSpec):
    """Find ``target`` (by name) or the best-seen object of an ``object_class``; write an ObjectEstimate."""

    target: str | None = Field(None, description="Name of the object to find (as the scene names it).")
    object_class: Literal["any", "cup", "bottle", "can", "cylinder", "box", "mug", "object"] | None = Field(
        None, description="Find any object of this class ('any': every pickable class) that is "
        "not already inside a container; the one seen best is chosen.")
    output: BBWriteOf("ObjectEstimate") = Field(..., description="Blackboard key that receives the estimate.")
    max_uncertainty_m: float = Field(0.01, gt=0, le=0.1, description="Estimates less certain than this "
                                     "(horizontal position, m) are refused as UNCERTAIN.")

    @model_validator(mode="after")
    def _one_of(self) -> "DetectObjectSpec":
        if (self.target is None) == (self.object_class is None):
            raise ValueError("give exactly one of 'target' (an object name) or 'object_class'")
        return self

    def cross_check(self, task):
        if task.scene_objects is None:
            return [("target" if self.target else "object_class", "detect_object needs a scene: the task has no 'scene'")]
        if self.target is not None and self.target not in task.scene_objects:
            return [("target", f"no object '{self.target}' in the scene"
                               f"{did_you_mean(self.target, task.scene_objects)}; objects: "
                               f"{', '.join(sorted(task.scene_objects)) or 'none'}")]
        return []


class DetectObject(Skill):
    """Render one RGB-D frame, segment the object, fit its shape model, write the estimate.

    SUCCESS when the object is seen and fitted with an uncertainty within ``max_uncertainty_m`` (the
    ObjectEstimate is written to ``output``); FAILURE with ``NO_OBJECT`` when it is not in view (or,
    for a class, when no such object is left outside the containers), ``UNCERTAIN`` when the
    fit is too uncertain (mostly hidden). Never RUNNING: one frame is taken and fitted within the tick.
    """

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        # Import perception (and with it scipy.optimize, ~0.1 s) here, before the run, not in the
        # first tick.
        from ..perception import detector  # noqa: F401

    def poll(self) -> Status:
        from ..perception.detector import MIN_PIXELS, detect_all, inside

        frame = self.plant.capture()
        found = detect_all(frame)
        containers = [e for e in found if e.shape == "container"]
        s = self.spec
        if s.target is not None:
            cands = [e for e in found if e.name == s.target]
            what = f"'{s.target}'"
            if not cands:
                inst = frame.instance_of(s.target)
                n_px = int((frame.segmentation == inst).sum()) if inst is not None else 0
                why = (f"too few pixels to fit ({n_px} px; {MIN_PIXELS} with depth needed)" if n_px
                       else "not in view")
                return self.fail("NO_OBJECT", f"{what}: {why} (frame at t={frame.sim_time_s:.2f} s, "
                                 f"{len(found)} objects seen)")
        else:
            cats = PICKABLE if s.object_class == "any" else [s.object_class]
            cands = [e for e in found if e.category in cats and e.shape != "container"
                     and not any(inside(e, c) for c in containers)]
            what = f"class {s.object_class}"
            if not cands:
                held = [e.name for e in found if e.shape != "container" and any(inside(e, c) for c in containers)]
                extra = f"; in containers: {', '.join(held)}" if held else ""
                return self.fail("NO_OBJECT", f"no object of {what} left outside the containers{extra}")
        best: ObjectEstimate = min(cands, key=lambda e: e.uncertainty_m)
        if best.uncertainty_m > s.max_uncertainty_m:
            hidden = best.features.get("occluded_outline")
            why = (f"{hidden:.0%} of its outline behind a nearer object" if hidden
                   else "cut by the image border" if best.features.get("truncated") else "mostly hidden?")
            return self.fail("UNCERTAIN", f"{best.name}: position uncertainty {best.uncertainty_m * 1000:.3g} mm "
                             f"above {s.max_uncertainty_m * 1000:.3g} mm ({best.n_points} points; {why})")
        self.write("output", best)
        x, y, z = best.position_m
        dims = ", ".join(f"{k[:-2]} {v:.3f}" for k, v in best.size_m.items())
        notes = ""
        if best.features.get("model_rejected"):
            notes += f"; {best.features['model_rejected']}: estimated from its points"
        moving = [n for n, _, _ in getattr(self.plant, "settle_report", {}).get("moving", ())]
        if best.name in moving:
            notes += "; it had not come to rest when the episode began"
        self.feedback_message = (f"found {best.name} ({best.category}, {best.shape}) [x {x:.3f} m, y {y:.3f} m, "
                                 f"z {z:.3f} m, {dims} m, uncertainty {best.uncertainty_m * 1000:.1f} mm, "
                                 f"{best.n_points} points{notes}]")
        return Status.SUCCESS
