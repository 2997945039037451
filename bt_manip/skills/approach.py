"""``approach``: open the gripper, go to a pre-grasp pose at a standoff, then straight in."""

from __future__ import annotations

import inspect

from pydantic import Field

from ..plant.panda import FINGER_MAX_M
from ..spec.base import BBReadOf, BBWriteOf, NodeSpec
from ..types import Grasp
from .motion import MotionSkill, unreachable_why


class ApproachSpec(NodeSpec):
    """Move to the best reachable grasp in ``grasp`` (a grasp or a ranked list)."""

    grasp: BBReadOf("Grasp", "list[Grasp]") = Field(..., description="Blackboard key holding a Grasp or a ranked list of them.")
    chosen: BBWriteOf("Grasp") | None = Field(None, description="Blackboard key that receives the grasp taken "
                                   "(transport and place read it).")
    standoff_m: float = Field(0.10, ge=0.02, le=0.30, description="Distance of the pre-grasp pose before the grasp (m).")
    speed_mps: float = Field(0.25, gt=0, le=1.0, description="Speed to the pre-grasp pose (m/s).")
    approach_speed_mps: float = Field(0.05, gt=0, le=0.25, description="Speed of the final straight line in (m/s).")
    open_margin_m: float = Field(0.005, ge=0, le=0.04, description="Opening beyond the object width on each side (m).")


class Approach(MotionSkill):
    """Pre-grasp at ``standoff_m`` along the approach direction, then a straight line to the grasp.

    SUCCESS when the TCP is at the grasp pose (within 2 mm); FAILURE with ``IK_UNREACHABLE`` when no
    candidate's pre-grasp and grasp poses are reachable with the arm clear of the table (tried
    best first; grasps the planner already found unreachable are skipped), ``TRACKING`` when the arm cannot follow; RUNNING while
    moving. The gripper opens to the grasp width plus margin on the way.
    """

    def plan(self) -> None:
        value = self.read("grasp")
        cands: list[Grasp] = list(value) if isinstance(value, (list, tuple)) else [value]
        from ..grasping.reach import make_reach

        tried = []
        for i, g in enumerate(cands):
            if g.reachable is False:
                tried.append(f"#{i} {g.kind} (unreachable in planning)")
                continue
            reach = make_reach(self.plant.arm, float(g.meta.get("support_z_m", self.plant.table_top_z)))
            pre = g.pregrasp(self.spec.standoff_m)
            ok_pre, _ = reach(pre, g.orn())
            ok_g = reach(g.pos(), g.orn())[0] if ok_pre else False
            if ok_pre and ok_g:
                self.chosen = g
                if self.spec.chosen is not None:
                    self.write("chosen", g)
                width = min(2 * FINGER_MAX_M, g.width_m + 2 * self.spec.open_margin_m)
                self.plant.arm.set_gripper(width, self.ctx.safety.max_grip_force_n)
                self.phases = [
                    ("to pre-grasp", pre, g.orn(), self.spec.speed_mps),
                    ("in to grasp", g.pos(), g.orn(), self.spec.approach_speed_mps),
                ]
                self.label = f"grasp #{i} {g.kind} {g.meta.get('label', '')}".strip()
                return
            why = reach.why
            if why.startswith("IK error"):  # say which of position and orientation missed, by how much
                params = inspect.signature(make_reach).parameters
                why = unreachable_why(self.plant.arm, pre if not ok_pre else g.pos(), g.orn(),
                                      params["tol_m"].default, params["tol_rad"].default)
            tried.append(f"#{i} {g.kind} q={g.quality:.2f} {'pre-grasp' if not ok_pre else 'grasp'}: {why}")
        shown = "; ".join(tried[:4]) + ("; ..." if len(tried) > 4 else "")
        self.refuse("IK_UNREACHABLE", f"none of {len(cands)} grasps is reachable ({shown})")
