"""``detect_object``: find an object with the RGB-D camera and write its pose and size."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from py_trees.common import Status
from pydantic import Field, model_validator

from ..errors import did_you_mean
from ..plant.scene import CATEGORY_MODELS
from ..spec.base import BB, BBWriteOf, NodeSpec, bb_key, is_bb_ref
from ..types import ObjectEstimate
from .base import Skill

PICKABLE = sorted(c for c, m in CATEGORY_MODELS.items() if m != "container")

#: A field holding an object's name, or ``"{key}"`` of a blackboard value that names one (a name, or
#: an ObjectEstimate: a ``for_each`` item over ``detect_objects``' list or over a list of names).
NameOrKey = Annotated[str, BB("read", ("str", "ObjectEstimate"))]


def name_of(value) -> str | None:
    """The object name a blackboard value stands for: a name, or an estimate's name; else None."""
    if isinstance(value, ObjectEstimate):
        return value.name
    if isinstance(value, str) and value:
        return value
    return None


class NamedTargetSpec(NodeSpec):
    """A spec whose ``target`` field is an object name or a blackboard key naming one."""

    def _bb(self, access: str) -> dict[str, str]:
        # ``target`` is a key only when written as "{key}"; a plain name is a literal.
        out = {}
        for f, a in self.bb_fields().items():
            value = getattr(self, f)
            if a == access and value is not None and (f in self._keys or is_bb_ref(value)):
                out[f] = self._keys.get(f) or bb_key(value)
        return out


class DetectObjectSpec(NamedTargetSpec):
    """Find ``target`` (by name, or the name on a blackboard key) or the best-seen object of an
    ``object_class``; write an ObjectEstimate."""

    target: NameOrKey | None = Field(
        None, description="Name of the object to find (as the scene names it), or a blackboard key "
        "\"{key}\" holding a name or an ObjectEstimate (a for_each item).")
    object_class: Literal["any", "cup", "bottle", "can", "cylinder", "box", "mug", "object"] | None = Field(
        None, description="Find any object of this class ('any': every pickable class) that is "
        "not already inside a container; the one seen best is chosen.")
    output: BBWriteOf("ObjectEstimate") = Field(..., description="Blackboard key that receives the estimate.")
    max_uncertainty_m: float = Field(0.01, gt=0, le=0.1, description="Estimates less certain than this "
                                     "(horizontal position, m) are refused as UNCERTAIN.")
    frames: int = Field(1, ge=1, le=5, description="Camera frames to try, one per tick, while the fit is too "
                        "uncertain (each frame has its own sensor noise; 1: refuse at once).")

    @model_validator(mode="after")
    def _one_of(self) -> "DetectObjectSpec":
        if (self.target is None) == (self.object_class is None):
            raise ValueError("give exactly one of 'target' (an object name or a \"{key}\") or 'object_class'")
        return self

    def cross_check(self, task):
        if task.scene_objects is None:
            return [("target" if self.target else "object_class", "detect_object needs a scene: the task has no 'scene'")]
        if self.target is not None and not is_bb_ref(self.target) and self.target not in task.scene_objects:
            hint = ""
            if self.target.startswith("{") or self.target.endswith("}"):
                hint = '; a blackboard key is written "{name}" (braces, letters, digits and _)'
            return [("target", f"no object '{self.target}' in the scene"
                               f"{did_you_mean(self.target, task.scene_objects)}; objects: "
                               f"{', '.join(sorted(task.scene_objects)) or 'none'}{hint}")]
        return []


def target_name(skill: Skill) -> tuple[str | None, str]:
    """(name, why-not) of a skill's ``target``: the literal, or the name its key holds."""
    t = skill.spec.target
    if not is_bb_ref(t):
        return t, ""
    value = skill.read("target")
    name = name_of(value)
    if name is None:
        return None, (f"{t} holds {value!r} ({type(value).__name__}), not an object name or an ObjectEstimate")
    return name, ""


class DetectObject(Skill):
    """Render an RGB-D frame, segment the object, fit its shape model, write the estimate.

    SUCCESS when the object is seen and fitted with an uncertainty within ``max_uncertainty_m`` (the
    ObjectEstimate is written to ``output``); FAILURE with ``NO_OBJECT`` when it is not in view (or,
    for a class, when no such object is left outside the containers; or a ``target`` key names no
    scene object), ``UNCERTAIN`` when the fit is still too uncertain after ``frames`` frames (mostly
    hidden), ``TYPE_MISMATCH`` when a ``target`` key holds neither a name nor an estimate,
    ``NO_VALUE`` when it has not been written. RUNNING only between the frames of a refit
    (``frames`` > 1); with one frame it is decided within the tick.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NO_OBJECT", "UNCERTAIN", "TYPE_MISMATCH", "NO_VALUE")

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        # Import perception (and with it scipy.optimize, ~0.1 s) here, before the run, not in the
        # first tick.
        from ..perception import detector  # noqa: F401

    def start(self) -> None:
        self.frames_taken = 0

    def poll(self) -> Status:
        from ..perception.detector import MIN_PIXELS, detect_all, inside

        frame = self.plant.capture()
        self.frames_taken += 1
        found = detect_all(frame)
        containers = [e for e in found if e.shape == "container"]
        s = self.spec
        if s.target is not None:
            name, why = target_name(self)
            if name is None:
                return self.fail("TYPE_MISMATCH", f"target {why}")
            if name not in self.plant.objects:
                return self.fail("NO_OBJECT", f"target {s.target} names '{name}': no such object in the scene; "
                                 f"objects: {', '.join(sorted(self.plant.objects))}")
            cands = [e for e in found if e.name == name]
            what = f"'{name}'"
            if not cands:
                inst = frame.instance_of(name)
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
            if self.frames_taken < s.frames:
                self.feedback_message = (f"{best.name}: uncertainty {best.uncertainty_m * 1000:.3g} mm in frame "
                                         f"{self.frames_taken}/{s.frames}; taking another")
                return Status.RUNNING
            return self.fail("UNCERTAIN", f"{best.name}: position uncertainty {best.uncertainty_m * 1000:.3g} mm "
                             f"above {s.max_uncertainty_m * 1000:.3g} mm ({best.n_points} points; {why}"
                             + (f"; {self.frames_taken} frames)" if self.frames_taken > 1 else ")"))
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
