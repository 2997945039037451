"""``detect_object``: find a named object and write its pose and size to the blackboard."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import Field

from ..plant.geometry import yaw_of
from ..plant.scene import BoxObject, CylinderObject
from ..spec.base import BBWrite, NodeSpec
from .base import Skill
from .types import ObjectEstimate


class DetectObjectSpec(NodeSpec):
    """Find ``target`` on the table and write an ObjectEstimate to ``output``."""

    target: str = Field(..., description="Name of the object in the scene.")
    output: BBWrite = Field(..., description="Blackboard key that receives the estimate.")

    def cross_check(self, task):
        if task.scene_objects is None:
            return [("target", "detect_object needs a scene: the task has no 'scene'")]
        if self.target not in task.scene_objects:
            from ..errors import did_you_mean

            return [("target", f"no object '{self.target}' in the scene"
                               f"{did_you_mean(self.target, task.scene_objects)}; objects: "
                               f"{', '.join(sorted(task.scene_objects)) or 'none'}")]
        return []


class DetectObject(Skill):
    """Locate ``target`` and write its pose, shape and size to ``output``.

    SUCCESS when the object is found on the table (the estimate is written); FAILURE with
    ``NO_OBJECT`` when there is no such object, or it is not on the table. Never RUNNING: the
    estimate is made within the tick.

    This walking-skeleton version reads the plant's pose of the object (uncertainty 0); the camera
    pipeline replaces it.
    """

    def poll(self) -> Status:
        name = self.spec.target
        obj = self.plant.objects.get(name)
        if obj is None:
            return self.fail("NO_OBJECT", f"no object named '{name}' in the scene")
        pos, orn = self.plant.true_pose(name)
        s = obj.spec
        if isinstance(s, CylinderObject):
            shape, size = "cylinder", {"radius_m": s.radius_m, "height_m": s.height_m}
        elif isinstance(s, BoxObject):
            shape, size = "box", {"x_m": s.size_m[0], "y_m": s.size_m[1], "z_m": s.size_m[2]}
        else:
            return self.fail("NO_OBJECT", f"'{name}' has no known primitive shape")
        if pos[2] < self.plant.table_top_z - 0.02:
            return self.fail("NO_OBJECT", f"'{name}' is not on the table (z {pos[2]:.3f} m)")
        est = ObjectEstimate(name, shape, tuple(float(v) for v in pos), float(yaw_of(orn)), size, 0.0,
                             "ground_truth", float(self.plant.table_top_z))
        self.write("output", est)
        self.feedback_message = (f"found {name} [x {pos[0]:.3f} m, y {pos[1]:.3f} m, z {pos[2]:.3f} m, "
                                 f"uncertainty 0.000 m]")
        return Status.SUCCESS
