"""``object_in_gripper``: is an object held between the fingers, as far as the gripper can tell?"""

from __future__ import annotations

from typing import ClassVar

from py_trees.common import Status
from pydantic import Field

from ..errors import did_you_mean
from ..skills.base import Skill
from ..skills.detect_object import NamedTargetSpec, NameOrKey, name_of
from ..spec.base import is_bb_ref


class ObjectInGripperSpec(NamedTargetSpec):
    """Check that the gripper holds ``object`` (or any object when ``object`` is omitted)."""

    object: NameOrKey | None = Field(None, description="Scene object that should be held (its name, or a "
                                     "blackboard key \"{key}\" holding a name or an ObjectEstimate); any "
                                     "object when omitted.")
    width_tolerance_m: float = Field(0.01, gt=0, le=0.04,
                                     description="Largest difference between the opening and the object's width (m).")
    min_width_m: float = Field(0.002, ge=0, le=0.02,
                               description="At or below this opening the fingers are closed on nothing (m).")

    def cross_check(self, task):
        if self.object is None or is_bb_ref(self.object):
            return []
        if task.scene_objects is None:
            return [("object", "object_in_gripper with an 'object' needs a scene: the task has no 'scene'")]
        if self.object not in task.scene_objects:
            return [("object", f"no object '{self.object}' in the scene{did_you_mean(self.object, task.scene_objects)}; "
                               f"objects: {', '.join(sorted(task.scene_objects)) or 'none'}")]
        return []


def object_widths_m(spec) -> list[float]:
    """Widths the fingers can close on for a scene object (empty when the shape gives none)."""
    shape = getattr(spec, "shape", None)
    if shape == "cylinder":
        return [2 * spec.radius_m]
    if shape == "box":
        return sorted(float(v) for v in spec.size_m)
    return []


class ObjectInGripper(Skill):
    """What the fingers sense: both in contact with the same body, at an opening that fits it.

    SUCCESS when both fingers touch the same body (``object``'s, if given), the opening is above
    ``min_width_m``, and (for objects of known shape) within ``width_tolerance_m`` of one of the
    object's widths; FAILURE with ``NOT_HELD`` otherwise (the message says which test failed),
    ``NO_OBJECT`` when an ``object`` key names no scene object, ``TYPE_MISMATCH`` when it holds
    neither a name nor an estimate. Never RUNNING.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NOT_HELD", "NO_OBJECT", "TYPE_MISMATCH")

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        self.expected = None
        self.widths: list[float] = []
        if self.spec.object is not None and not is_bb_ref(self.spec.object):
            self._expect(self.spec.object)

    def _expect(self, name: str) -> None:
        obj = self.plant.objects[name]
        self.expected = obj.body
        self.widths = object_widths_m(obj.spec)

    def poll(self) -> Status:
        what = self.spec.object or "an object"
        if self.spec.object is not None and is_bb_ref(self.spec.object):
            value = self.read("object")
            what = name_of(value)
            if what is None:
                return self.fail("TYPE_MISMATCH", f"object {self.spec.object} holds {value!r} "
                                 f"({type(value).__name__}), not an object name or an ObjectEstimate")
            if what not in self.plant.objects:
                return self.fail("NO_OBJECT", f"object {self.spec.object} names '{what}': no such object in "
                                 f"the scene; objects: {', '.join(sorted(self.plant.objects))}")
            self._expect(what)
        width = self.plant.arm.gripper_width()
        body = self.plant.grasped_body()
        left, right = self.plant.finger_contacts()
        if body is None:
            return self.fail("NOT_HELD", f"{what} is not between the fingers [contacts left {len(left)}, "
                                         f"right {len(right)}, opening {width:.4f} m]")
        if self.expected is not None and body != self.expected:
            return self.fail("NOT_HELD", f"the fingers hold {self.plant.body_name(body)}, not {what} "
                                         f"[opening {width:.4f} m]")
        if width <= self.spec.min_width_m:
            return self.fail("NOT_HELD", f"fingers closed to {width:.4f} m <= {self.spec.min_width_m:.4f} m")
        if self.widths:
            err = min(abs(width - w) for w in self.widths)
            if err > self.spec.width_tolerance_m:
                return self.fail("NOT_HELD", f"opening {width:.4f} m does not fit {what} (widths "
                                             f"{', '.join(f'{w:.3f}' for w in self.widths)} m, off by {err:.4f} m)")
            self.feedback_message = (f"holding {self.plant.body_name(body)} [opening {width:.4f} m, "
                                     f"off by {err:.4f} m]")
        else:
            self.feedback_message = f"holding {self.plant.body_name(body)} [opening {width:.4f} m]"
        return Status.SUCCESS
