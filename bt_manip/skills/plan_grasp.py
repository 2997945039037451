"""``plan_grasp``: ranked antipodal grasps from an object estimate (force closure, or a heuristic)."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from py_trees.common import Status
from pydantic import Field, model_validator

from ..spec.base import BBReadOf, BBWriteOf, NodeSpec
from ..types import Grasp, ObjectEstimate
from .base import Skill


def label_of(g: Grasp) -> str:
    """``top yaw 270``, ``handle +``: the kind, then the planner's label of the candidate."""
    label = g.meta.get("label", "") or g.kind
    return label if label.startswith(g.kind) else f"{g.kind} {label}"


def handover_ahead_m(g: Grasp) -> float:
    """How far (m) the held object's centre lies ahead of the TCP along the hand's x axis, the axis
    ``handover`` turns toward the person (0 for a grasp centred on the object)."""
    return float(g.meta.get("object_in_tcp_m", (0.0, 0.0, 0.0))[0])


class PlanGraspSpec(NodeSpec):
    """Plan grasps for the object in ``object`` and write the ranked list, best first, to ``output``."""

    object: BBReadOf("ObjectEstimate") = Field(..., description="Blackboard key holding an ObjectEstimate.")
    output: BBWriteOf("list[Grasp]") = Field(..., description="Blackboard key that receives the ranked grasp list.")
    planner: Literal["force_closure", "heuristic"] = Field(
        "force_closure", description="force_closure: friction-cone quality, collisions and IK; "
        "heuristic: the shortest graspable dimension (the baseline).")
    depth_m: float = Field(0.03, gt=0, le=0.035, description="Top grasps: depth below the object's top (m).")
    clearance_m: float = Field(0.004, ge=0.0, le=0.02, description="Free gap on each side of the object when open (m).")
    friction: float = Field(0.5, gt=0.05, le=2.0, description="Friction coefficient assumed at the fingers.")
    grip_force_n: float = Field(20.0, gt=0, description="Grip force the grasp will be closed with (N); at most the "
                                "task's max_grip_force_n (the default is lowered to it when the task lowers that).")
    mass_kg: float | None = Field(None, gt=0, le=20.0, description="Object mass (kg); default: volume x density.")
    density_kg_m3: float = Field(1000.0, gt=10, le=20000, description="Density assumed when mass_kg is not given.")
    standoff_m: float = Field(0.10, ge=0.02, le=0.30, description="Pre-grasp standoff checked for reach (m).")
    kinds: tuple[Literal["top", "side", "handle"], ...] | None = Field(
        None, min_length=1, description="Keep only grasps of these kinds (top, side, handle); all when omitted.")
    handle_side: Literal["+", "-"] | None = Field(
        None, description="Keep only handle grasps with the hand turned this way ('handle +' or 'handle -' in the "
        "feedback: '+' has the hand's x axis pointing from the handle into the mug's body, '-' away from it).")
    min_width_m: float = Field(0.0, ge=0.0, le=0.08, description="Keep only grasps at least this wide between the "
                               "fingers (m).")
    max_width_m: float = Field(0.08, gt=0.0, le=0.08, description="Keep only grasps at most this wide (m).")
    for_handover: bool = Field(False, description="Rank first the grasps that hold the object's body out in front of "
                               "the fingers along the hand's x axis: the handover skill turns that axis toward the "
                               "person, so their hand meets the object, not the fingers.")

    @model_validator(mode="after")
    def _widths(self) -> "PlanGraspSpec":
        if self.min_width_m > self.max_width_m:
            raise ValueError(f"min_width_m {self.min_width_m} m is above max_width_m {self.max_width_m} m")
        if self.handle_side is not None and self.kinds is not None and "handle" not in self.kinds:
            raise ValueError("handle_side selects handle grasps, but kinds leaves handle grasps out")
        return self

    def cross_check(self, task):
        lim = task.safety.max_grip_force_n
        if "grip_force_n" in self.model_fields_set and self.grip_force_n > lim:
            return [("grip_force_n", f"{self.grip_force_n} N is above the task's safety limit max_grip_force_n = "
                                     f"{lim} N: no skill may close harder, so the plan would count on a grip that "
                                     f"never comes; the largest value allowed is {lim} N")]
        return []


class PlanGrasp(Skill):
    """Generate antipodal candidates from the estimate, filter, and rank them.

    SUCCESS when at least one grasp survives (the ranked list is written to ``output``; with the
    force-closure planner, grasps found reachable by IK come first); FAILURE with ``NO_GRASP`` when
    every candidate is too wide for the 80 mm stroke, reaches into the table, hits other objects,
    is not force closure, or (heuristic) the object is too heavy for the grip, or when none passes
    the preferences (``kinds``, ``handle_side``, the width range: the message says what each left
    out). ``for_handover`` reorders the list, reachable grasps still first. Never RUNNING.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NO_GRASP",)

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        from ..grasping import planners, reach  # noqa: F401  (imported before the run, not in a tick)

    def poll(self) -> Status:
        from ..grasping.planners import PlanParams, plan

        est: ObjectEstimate = self.read("object")
        s = self.spec
        grip_n = min(s.grip_force_n, self.ctx.safety.max_grip_force_n)  # no skill may close harder
        params = PlanParams(planner=s.planner, friction=s.friction, grip_force_n=grip_n,
                            mass_kg=s.mass_kg, density_kg_m3=s.density_kg_m3, depth_m=s.depth_m,
                            clearance_m=s.clearance_m, standoff_m=s.standoff_m,
                            current_orn=tuple(self.plant.arm.tcp_pose()[1]))
        base = np.array(self.plant.spec.robot.base_position_m[:2])
        from ..grasping.reach import make_reach

        reach = make_reach(self.plant.arm, est.support_z_m)
        grasps, stats = plan(est, params, base, self.obstacle_points(est.name), reach)
        if not grasps:
            why = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in stats.items() if v and k != "candidates")
            return self.fail("NO_GRASP", f"{est.name} ({est.shape}): none of {stats['candidates']} candidates "
                             f"is usable ({why or 'no candidates for this shape'})")
        kept, dropped = self.preferred(grasps)
        if not kept:
            have = sorted({label_of(g) for g in grasps})
            return self.fail("NO_GRASP", f"{est.name}: none of the {len(grasps)} usable grasps passes the "
                             f"preferences ({'; '.join(dropped)}); usable: {', '.join(have)}")
        grasps = kept
        if s.for_handover:
            # Stable: the planner's order (reachable first, then quality) within equal offsets.
            grasps = sorted(grasps, key=lambda g: (g.reachable is False, -round(handover_ahead_m(g), 3)))
        self.write("output", grasps)
        b = grasps[0]
        reach = {True: "reachable", False: "unreachable", None: "reach unchecked"}[b.reachable]
        label = label_of(b)
        if s.for_handover:
            label += f", body {handover_ahead_m(b):+.3f} m ahead of the fingers"
        self.feedback_message = (f"{len(grasps)} grasps ({s.planner}) [best {label}, "
                                 f"width {b.width_m:.3f} m, quality {b.quality:.2f}, {reach}; "
                                 f"{stats.get('reachable', 0)} reachable of {stats.get('ik_checks', 0)} checked]")
        return Status.SUCCESS

    def preferred(self, grasps: list[Grasp]) -> tuple[list[Grasp], list[str]]:
        """The grasps that pass ``kinds``, ``handle_side`` and the width range, in order; and for each
        test that removed some, what it removed."""
        s = self.spec
        tests = []
        if s.kinds is not None:
            tests.append((f"kinds {', '.join(s.kinds)}", lambda g: g.kind in s.kinds))
        if s.handle_side is not None:
            tests.append((f"handle_side {s.handle_side}",
                          lambda g: g.kind == "handle" and label_of(g).endswith(s.handle_side)))
        if s.min_width_m > 0 or s.max_width_m < 0.08:
            tests.append((f"width {s.min_width_m:.3f}-{s.max_width_m:.3f} m",
                          lambda g: s.min_width_m - 1e-9 <= g.width_m <= s.max_width_m + 1e-9))
        dropped = []
        for text, ok in tests:
            out = [g for g in grasps if ok(g)]
            if len(out) < len(grasps):
                dropped.append(f"{text} left out {len(grasps) - len(out)}")
            grasps = out
        return grasps, dropped

    def obstacle_points(self, target: str) -> np.ndarray:
        """Points of everything but the target, the table and the robot in the latest camera frame."""
        from ..perception.points import backproject

        frame = self.plant.last_frame
        if frame is None or self.spec.planner == "heuristic":
            return np.zeros((0, 3))
        ids = [i for i, (name, cat) in frame.labels.items() if name != target and cat not in ("table", "robot")]
        if not ids:
            return np.zeros((0, 3))
        pts = backproject(frame, np.isin(frame.segmentation, ids))
        return pts[::2] if len(pts) > 4000 else pts
