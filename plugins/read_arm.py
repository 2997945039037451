"""``read_arm``: write what the arm senses about itself to the blackboard (a leaf, no motion).

An example plugin of a leaf skill: a :class:`~bt_manip.NodeSpec` with a blackboard read field
(``BBReadOf``) and a write field (``BBWriteOf``), a :class:`~bt_manip.skills.base.Skill` that reads
the arm's state through the plant (the TCP pose from the joint encoders, the gripper opening, which
body the fingers hold) and fails with a reason code. See docs/plugins.md.
"""

from __future__ import annotations

import math
from typing import ClassVar

from py_trees.common import Status
from pydantic import Field

from bt_manip import NodeSpec
from bt_manip.plant.geometry import quat_to_matrix
from bt_manip.skills.base import Skill
from bt_manip.skills.carry import object_bottom
from bt_manip.spec.base import BBReadOf, BBWriteOf


class ReadArmSpec(NodeSpec):
    """Write the TCP pose, the gripper opening and what is held to ``output``."""

    output: BBWriteOf("ArmState") = Field(..., description="Blackboard key that receives the arm's state (a dict).")
    grasp: BBReadOf("Grasp") | None = Field(None, description="Blackboard key of the grasp the held object was "
                                            "taken with (approach.chosen): adds where the object's bottom is.")
    require_held: bool = Field(False, description="Fail with NOT_HELD when the fingers hold nothing.")


class ReadArm(Skill):
    """Read the arm's own sensors and write them as a dict.

    SUCCESS with ``output`` holding ``tcp_m`` [x, y, z] (m, world), ``tcp_yaw_rad`` (the yaw of the
    hand's x axis), ``gripper_width_m``, ``held`` (the name of the body between both fingers, or
    None) and, with ``grasp``, ``object_bottom_m`` (where the held object's bottom centre is, from the
    grasp's offset); FAILURE with ``NOT_HELD`` when ``require_held`` and nothing is held,
    ``NO_VALUE`` when ``grasp`` names a key not written yet. Never RUNNING.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NOT_HELD", "NO_VALUE")

    def poll(self) -> Status:
        arm = self.plant.arm
        pos, orn = arm.tcp_pose()
        x = quat_to_matrix(orn)[:, 0]
        body = self.plant.grasped_body()
        held = None if body is None else self.plant.body_name(body)
        if self.spec.require_held and held is None:
            return self.fail("NOT_HELD", f"nothing between the fingers [opening {arm.gripper_width():.4f} m]")
        state = {"tcp_m": [round(float(v), 5) for v in pos], "tcp_yaw_rad": round(math.atan2(x[1], x[0]), 5),
                 "gripper_width_m": round(arm.gripper_width(), 5), "held": held}
        if self.spec.grasp is not None:
            g = self.read("grasp")
            state["object_bottom_m"] = [round(float(v), 5) for v in object_bottom(pos, orn, g)]
        self.write("output", state)
        self.feedback_message = (f"tcp [{', '.join(f'{v:.3f}' for v in pos)}] m, opening "
                                 f"{state['gripper_width_m']:.4f} m, holding {held or 'nothing'}")
        return Status.SUCCESS


def register(registry) -> None:
    """Add ``read_arm`` (a leaf that does not move: no Safety wrapper)."""
    registry.register("read_arm", ReadArmSpec, ReadArm)
