"""Success criteria: judged on the plant's ground truth after the run, whatever the tree returned.

Each criterion is ``evaluate(spec, plant) -> (ok, measured)`` where ``measured`` is a dict of the
numbers it looked at; the report lists them.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from .spec.base import AngleRad, Spec, WorldM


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
    """The object's centre is within ``tolerance_m`` (horizontally) of ``position_m`` and at rest on a
    surface; with ``yaw_rad``, also turned to that yaw within ``yaw_tolerance_rad``."""

    object: str = Field(..., description="Object name in the scene.")
    position_m: tuple[WorldM, WorldM] = Field(..., description="Target (x, y) in world metres.")
    tolerance_m: float = Field(0.01, gt=0, le=0.5, description="Largest horizontal distance from the target (m).")
    upright_tolerance_rad: float = Field(0.2, gt=0, le=3.2, description="Largest tilt from upright (rad).")
    yaw_rad: AngleRad | None = Field(None, description="Yaw of the object's x axis (rad, world), judged by its "
                                     "symmetry: a box's modulo a half turn, a cylinder's not at all, any other "
                                     "shape's modulo a full turn; not checked when omitted.")
    yaw_tolerance_rad: float = Field(0.1, gt=0, le=3.2, description="Largest yaw error (rad), with yaw_rad.")


def symmetry_period_rad(obj_spec) -> float | None:
    """The yaw period of an object's shape: pi for a box, None (any yaw) for a cylinder, 2 pi else."""
    shape = getattr(obj_spec, "shape", None)
    if shape == "cylinder":
        return None
    if shape == "box":
        return math.pi
    return 2 * math.pi


def yaw_error(yaw: float, goal: float, period: float | None) -> float:
    """Smallest |yaw - goal| over the shape's symmetry (0 when any yaw looks the same)."""
    if period is None:
        return 0.0
    d = (yaw - goal) % period
    return float(min(d, period - d))


def object_at(spec: ObjectAtSpec, plant) -> tuple[bool, dict]:
    """Horizontal distance to the target within tolerance, object upright and not held, and (with
    ``yaw_rad``) its yaw within ``yaw_tolerance_rad`` modulo its shape's symmetry."""
    from .plant.geometry import quat_to_matrix

    o = plant.objects[spec.object]
    pos, orn = plant.true_pose(spec.object)
    R = quat_to_matrix(orn)
    err = float(np.hypot(pos[0] - spec.position_m[0], pos[1] - spec.position_m[1]))
    tilt = float(np.arccos(np.clip(R[2, 2], -1, 1)))
    held = plant.grasped_body() == o.body
    ok = err <= spec.tolerance_m and tilt <= spec.upright_tolerance_rad and not held
    out = {"error_m": round(err, 5), "tilt_rad": round(tilt, 4), "held": held,
           "position_m": np.round(pos, 4).tolist()}
    if spec.yaw_rad is not None:
        yaw = float(math.atan2(R[1, 0], R[0, 0]))
        period = symmetry_period_rad(o.spec)
        yerr = yaw_error(yaw, spec.yaw_rad, period)
        ok = ok and yerr <= spec.yaw_tolerance_rad
        out.update({"yaw_rad": round(yaw, 4), "yaw_error_rad": round(yerr, 4),
                    "symmetry": {None: "any yaw", math.pi: "half turn", 2 * math.pi: "full turn"}[period]})
    return ok, out


class ObjectOnSpec(Spec):
    """``object`` rests on top of ``support``: touching it, its bottom at the support's top, its
    centre over the support's top face, upright, and not held."""

    object: str = Field(..., description="The object that should rest on top (scene name).")
    support: str = Field(..., description="The object it should rest on (scene name).")
    height_tolerance_m: float = Field(0.01, gt=0, le=0.1, description="Largest gap between the object's bottom "
                                      "and the support's top (m).")
    upright_tolerance_rad: float = Field(0.2, gt=0, le=3.2, description="Largest tilt from upright (rad).")
    margin_m: float = Field(0.0, ge=0, le=0.1, description="How far inside the support's top face the object's "
                            "centre must be (m).")


def object_on(spec: ObjectOnSpec, plant) -> tuple[bool, dict]:
    """Judged on the ground truth: the two bodies touch, the object's lowest point is within
    ``height_tolerance_m`` of the support's highest, the object's centre lies over the support's
    top face (a box's rectangle in its own frame, a cylinder's circle, else its bounding box), the
    object is upright and the robot does not hold it."""
    import pybullet as p

    from .plant.geometry import quat_to_matrix

    a, b = plant.objects[spec.object], plant.objects[spec.support]
    pa, oa = plant.true_pose(spec.object)
    pb, ob = plant.true_pose(spec.support)
    touching = bool(p.getContactPoints(bodyA=a.body, bodyB=b.body, physicsClientId=plant.client))
    a_low = float(p.getAABB(a.body, physicsClientId=plant.client)[0][2])
    (bx0, by0, _), (bx1, by1, b_top) = p.getAABB(b.body, physicsClientId=plant.client)
    gap = a_low - float(b_top)
    Rb = quat_to_matrix(ob)
    local = Rb.T @ (np.asarray(pa, dtype=float) - np.asarray(pb, dtype=float))
    shape = getattr(b.spec, "shape", None)
    if shape == "box":
        half = np.array(b.spec.size_m, dtype=float)[:2] / 2 - spec.margin_m
        inside = bool(abs(local[0]) <= half[0] and abs(local[1]) <= half[1])
    elif shape == "cylinder":
        inside = bool(math.hypot(local[0], local[1]) <= b.spec.radius_m - spec.margin_m)
    else:
        inside = bool(bx0 + spec.margin_m <= pa[0] <= bx1 - spec.margin_m
                      and by0 + spec.margin_m <= pa[1] <= by1 - spec.margin_m)
    tilt = float(np.arccos(np.clip(quat_to_matrix(oa)[2, 2], -1, 1)))
    held = plant.grasped_body() == a.body
    ok = touching and abs(gap) <= spec.height_tolerance_m and inside and tilt <= spec.upright_tolerance_rad \
        and not held
    return ok, {"touching": touching, "gap_m": round(gap, 4), "over_top_face": inside,
                "offset_m": np.round(local[:2], 4).tolist(), "tilt_rad": round(tilt, 4), "held": held,
                "position_m": np.round(pa, 4).tolist()}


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
    inside: list[str] = []
    outside: list[str] = []
    for n in names:
        o = plant.objects[n]
        pos, _ = plant.true_pose(n)
        olo, ohi = (np.array(v) for v in p.getAABB(o.body, -1, physicsClientId=plant.client))
        centre = (olo + ohi) / 2
        ok = (lo[0] <= centre[0] <= hi[0] and lo[1] <= centre[1] <= hi[1] and olo[2] >= lo[2] - 0.005
              and olo[2] <= hi[2] and held != o.body)
        (inside if ok else outside).append(n)
    return not outside, {"inside": inside, "outside": outside}
