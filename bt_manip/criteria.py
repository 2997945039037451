"""Success criteria: judged on the plant's ground truth after the run, whatever the tree returned.

Each criterion is ``evaluate(spec, plant) -> (ok, measured)`` where ``measured`` is a dict of the
numbers it looked at; the report lists them.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from .spec.base import Spec, WorldM


class ObjectLiftedSpec(Spec):
    """The object is at least ``min_height_m`` above where it started, and (optionally) in the gripper."""

    object: str = Field(..., description="Object name in the scene.")
    min_height_m: float = Field(..., gt=0, le=1.0, description="Required rise above the start (m).")
    in_gripper: bool = Field(True, description="Also require both fingers to touch the object.")


def object_lifted(spec: ObjectLiftedSpec, plant) -> tuple[bool, dict]:
    """The object's centre rose at least ``min_height_m`` and is held between both fingers."""
    o = plant.objects[spec.object]
    pos, _ = plant.true_pose(spec.object)
    rise = float(pos[2] - o.initial_pos[2])
    held = plant.grasped_body() == o.body
    ok = rise >= spec.min_height_m and (held or not spec.in_gripper)
    return ok, {"rise_m": round(rise, 4), "held": held, "position_m": np.round(pos, 4).tolist()}


class ObjectAtSpec(Spec):
    """The object's centre is within ``tolerance_m`` (horizontally) of ``position_m`` and at rest on a surface."""

    object: str = Field(..., description="Object name in the scene.")
    position_m: tuple[WorldM, WorldM] = Field(..., description="Target (x, y) in world metres.")
    tolerance_m: float = Field(0.01, gt=0, le=0.5, description="Largest horizontal distance from the target (m).")
    upright_tolerance_rad: float = Field(0.2, gt=0, le=3.2, description="Largest tilt from upright (rad).")


def object_at(spec: ObjectAtSpec, plant) -> tuple[bool, dict]:
    """Horizontal distance to the target within tolerance, object upright and not held."""
    from .plant.geometry import quat_to_matrix

    o = plant.objects[spec.object]
    pos, orn = plant.true_pose(spec.object)
    err = float(np.hypot(pos[0] - spec.position_m[0], pos[1] - spec.position_m[1]))
    tilt = float(np.arccos(np.clip(quat_to_matrix(orn)[2, 2], -1, 1)))
    held = plant.grasped_body() == o.body
    ok = err <= spec.tolerance_m and tilt <= spec.upright_tolerance_rad and not held
    return ok, {"error_m": round(err, 5), "tilt_rad": round(tilt, 4), "held": held,
                "position_m": np.round(pos, 4).tolist()}


class HandedOverSpec(Spec):
    """The person's hand holds the object, and the robot let go only after the person pulled."""

    object: str = Field(..., description="Object name in the scene.")


def handed_over(spec: HandedOverSpec, plant) -> tuple[bool, dict]:
    """The scene's handover partner caught the object after the robot released it, the release
    came after the pull reached the handover threshold, and the fingers no longer touch it."""
    partner = getattr(plant, "partner", None)
    if partner is None:
        return False, {"partner": None}
    o = plant.objects[spec.object]
    rep = partner.report()
    left, right = plant.finger_contacts()
    in_fingers = o.body in left or o.body in right
    t_rel, t_thr = rep["t_release_s"], rep["t_threshold_s"]
    early = t_rel is not None and (t_thr is None or t_rel < t_thr)
    ok = bool(partner.caught and partner.obj == o.body and not early and not in_fingers)
    rep.update({"released_before_pull": early, "in_fingers": in_fingers})
    return ok, rep


class AllInContainerSpec(Spec):
    """Every object (or those listed) rests inside the container, upright enough, not held."""

    container: str = Field(..., description="Name of the container object (a tray).")
    objects: tuple[str, ...] | None = Field(None, description="Objects that must be inside; default: every "
                                            "other object of the scene.")


def all_in_container(spec: AllInContainerSpec, plant) -> tuple[bool, dict]:
    """Each object's centre lies within the container's footprint, above its floor and below its
    rim, and the object is not held by the robot."""
    import pybullet as p

    cont = plant.objects[spec.container]
    lo, hi = (np.array(v) for v in p.getAABB(cont.body, -1, physicsClientId=plant.client))
    names = spec.objects or tuple(n for n in plant.objects if n != spec.container)
    held = plant.grasped_body()
    inside, outside = [], []
    for n in names:
        o = plant.objects[n]
        pos, _ = plant.true_pose(n)
        olo, ohi = (np.array(v) for v in p.getAABB(o.body, -1, physicsClientId=plant.client))
        centre = (olo + ohi) / 2
        ok = (lo[0] <= centre[0] <= hi[0] and lo[1] <= centre[1] <= hi[1] and olo[2] >= lo[2] - 0.005
              and olo[2] <= hi[2] and held != o.body)
        (inside if ok else outside).append(n)
    return not outside, {"inside": inside, "outside": outside}
