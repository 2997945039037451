"""Antipodal two-finger grasp candidates for the shape models perception fits.

Each candidate is a TCP pose (z: approach direction, y: closing axis), the object width between the
fingers, and the two contacts (point and inward surface normal) that :mod:`quality` scores.

* cylinder (cup, bottle, can): top grasps across the diameter at several closing yaws; side grasps
  from directions around the line from the robot base, at two heights, centred or slightly back
  so that the palm clears the object.
* box: top grasps across each horizontal side, at the centre and a quarter off along the other side;
  side grasps across each horizontal side when the box is tall enough for the palm to clear the table.
* mug: the handle, top-down, closing across it (the mug's body is wider than the stroke, so its
  candidates are dropped by the stroke check).
* points (no shape model) and sphere: sampled on the point cloud, see :mod:`.cloud`.
"""

from __future__ import annotations

import math

import numpy as np

from ..types import ObjectEstimate
from . import gripper
from .candidate_type import PALM_CLEARANCE_M, Candidate, frame_quat

#: Mug handle grasp in the mug frame (+y towards the handle): 6.6 mm inside the handle's outer
#: edge (mug-local y 0.0806) and 0.068 m above the mug's base.
MUG_HANDLE_INSET_M = 0.0066
MUG_HANDLE_HEIGHT_M = 0.068


def _h(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle), 0.0])


def top_depth(est: ObjectEstimate, depth_m: float) -> float:
    """TCP height of a top grasp: ``depth_m`` below the top, but the fingertips above the support."""
    top = est.top_z_m
    lowest = est.support_z_m + gripper.FINGERTIP_BEYOND_TCP_M + 0.006
    return max(top - min(depth_m, 0.8 * est.height_m), lowest)


def cylinder_candidates(est: ObjectEstimate, depth_m: float, base_xy: np.ndarray) -> list[Candidate]:
    c = np.array(est.position_m)
    r = est.size_m["radius_m"]
    h = est.size_m["height_m"]
    s = est.support_z_m
    unc = math.asin(min(1.0, est.uncertainty_m / r))
    out = []
    z = top_depth(est, depth_m)
    for k in range(12):
        yaw = k * math.pi / 6
        y = _h(yaw)
        p = np.array([c[0], c[1], z])
        contacts = [(p + r * y, -y), (p - r * y, y)]
        out.append(Candidate("top", p, frame_quat(np.array([0, 0, -1.0]), y), np.array([0, 0, -1.0]), y,
                             2 * r, contacts, unc, f"top yaw {math.degrees(yaw):.0f}"))
    # Side grasps: the palm spans +-0.036 m vertically, so the TCP must be that high above the support.
    radial = math.atan2(c[1] - base_xy[1], c[0] - base_xy[0])
    z_lo = s + 0.036 + 0.006
    z_hi = s + h - 0.02
    if z_hi >= z_lo:
        heights = sorted({round(z_lo, 4), round(min(z_hi, s + 0.6 * h), 4), round(z_hi, 4)})
        back_min = max(0.0, r - PALM_CLEARANCE_M)
        for daz in (-60, -30, 0, 30, 60):
            th = radial + math.radians(daz)
            a = _h(th)
            for zt in heights:
                for back in (back_min, back_min + 0.006):
                    if back >= r:
                        continue
                    half = math.sqrt(r * r - back * back)
                    centre = np.array([c[0], c[1], zt]) - back * a
                    for flip in (1.0, -1.0):
                        y = flip * _h(th + math.pi / 2)
                        # Contacts on the chord; normals point to the axis.
                        pts = [centre + half * y, centre - half * y]
                        ns = []
                        for q in pts:
                            d = np.array([c[0] - q[0], c[1] - q[1], 0.0])
                            ns.append(d / np.linalg.norm(d))
                        out.append(Candidate("side", centre, frame_quat(a, y), a, y, 2 * half,
                                             list(zip(pts, ns)), unc,
                                             f"side az {daz:+d} z {zt - s:.3f} back {back:.3f}"))
    return out


def box_candidates(est: ObjectEstimate, depth_m: float, base_xy: np.ndarray) -> list[Candidate]:
    c = np.array(est.position_m)
    yaw = est.yaw_rad
    ax, ay = _h(yaw), _h(yaw + math.pi / 2)
    sx, sy, sz = est.size_m["x_m"], est.size_m["y_m"], est.size_m["z_m"]
    s = est.support_z_m
    unc = min(math.pi / 2, est.yaw_uncertainty_rad + est.uncertainty_m / max(0.01, min(sx, sy)))
    out = []
    z = top_depth(est, depth_m)
    for close_ax, other_ax, width, length, name in ((ax, ay, sx, sy, "x"), (ay, ax, sy, sx, "y")):
        for off in (0.0, 0.25 * length, -0.25 * length):
            if off and length < 0.06:
                continue
            p = np.array([c[0], c[1], z]) + off * other_ax
            contacts = [(p + width / 2 * close_ax, -close_ax), (p - width / 2 * close_ax, close_ax)]
            for flip in (1.0, -1.0):
                y = flip * close_ax
                out.append(Candidate("top", p, frame_quat(np.array([0, 0, -1.0]), y), np.array([0, 0, -1.0]),
                                     y, width, contacts, unc, f"top across {name}, offset {off:+.3f}"))
        # Side grasps: approach along the other horizontal axis, towards the face nearer the robot.
        zt = s + max(0.042, 0.5 * sz)
        if zt <= s + sz - 0.015:
            for sign in (1.0, -1.0):
                a = sign * other_ax
                face = np.array([c[0], c[1], zt]) - a * (length / 2)
                if np.dot(face[:2] - base_xy, a[:2]) < 0:  # approach must point away from the base
                    continue
                centre = face + a * min(length / 2, PALM_CLEARANCE_M - 0.004)
                contacts = [(centre + width / 2 * close_ax, -close_ax), (centre - width / 2 * close_ax, close_ax)]
                for flip in (1.0, -1.0):
                    y = flip * close_ax
                    out.append(Candidate("side", centre, frame_quat(a, y), a, y, width, contacts, unc,
                                         f"side across {name}"))
    return out


def mug_candidates(est: ObjectEstimate, depth_m: float, base_xy: np.ndarray) -> list[Candidate]:
    f = est.features
    if "handle_dir" not in f:
        return []
    c = np.array(est.position_m)
    u = np.array([f["handle_dir"][0], f["handle_dir"][1], 0.0])
    radial = f["handle_reach_m"] - MUG_HANDLE_INSET_M
    p = np.array([c[0], c[1], est.support_z_m + MUG_HANDLE_HEIGHT_M]) + radial * u
    across = np.array([-u[1], u[0], 0.0])
    width = float(np.clip(f.get("handle_width_m", 0.011), 0.006, 0.03))
    unc = min(math.pi / 2, est.yaw_uncertainty_rad + est.uncertainty_m / max(radial, 0.01))
    contacts = [(p + width / 2 * across, -across), (p - width / 2 * across, across)]
    out = []
    for flip in (1.0, -1.0):
        y = flip * across
        out.append(Candidate("handle", p, frame_quat(np.array([0, 0, -1.0]), y), np.array([0, 0, -1.0]), y,
                             width, contacts, unc, f"handle {'+' if flip > 0 else '-'}"))
    # The body: a top grasp across the rim's diameter (wider than the stroke: dropped by the planner).
    r = est.size_m["radius_m"]
    pb = np.array([c[0], c[1], top_depth(est, depth_m)])
    contacts = [(pb + r * across, -across), (pb - r * across, across)]
    out.append(Candidate("top", pb, frame_quat(np.array([0, 0, -1.0]), across), np.array([0, 0, -1.0]), across,
                         2 * r, contacts, 0.0, "body top"))
    return out


GENERATORS = {"cylinder": cylinder_candidates, "box": box_candidates, "mug": mug_candidates}


def candidates(est: ObjectEstimate, depth_m: float, base_xy) -> list[Candidate]:
    """Candidates for the estimate's shape model; sampled on its cloud (:mod:`.cloud`) for a
    model-free estimate (``points``) and a ball (``sphere``)."""
    if est.shape in ("points", "sphere") and "bound" in est.features:
        from .cloud import cloud_candidates

        return cloud_candidates(est, depth_m, np.asarray(base_xy, dtype=float))
    gen = GENERATORS.get(est.shape)
    return gen(est, depth_m, np.asarray(base_xy, dtype=float)) if gen else []
