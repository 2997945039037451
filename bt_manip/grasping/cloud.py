"""Grasp candidates sampled on a point cloud: for estimates without a shape model, and balls.

An estimate of shape ``points`` (or ``sphere``) carries the seen surface (``features['points']``
with ``normals``) and a conservative bound of the object (``features['bound']``: see
:mod:`bt_manip.perception.cloud`). A two-finger grasp is sampled as a hand frame (approach and
closing axis) and a position:

* **top** grasps: 12 closing directions (every 15 deg), the hand centred on the bound's footprint
  and a quarter of its length either side along the fingers' width, at two depths below its top;
* **side** grasps: horizontal approaches from the robot's side (the radial line and +-30 deg,
  +-60 deg), the palm just clear of the bound's near side, at the heights where the palm clears
  the table.

For each, the bound's points in the slab the fingers sweep give the width to open to and the
centre to close on (the hand is moved along the closing axis to centre them); the two contacts are
the slab's outermost points along the closing axis, each with the inward normal of the seen
surface there (the mean of the seen normals within a few millimetres), or, where that outermost
point is in the hidden part of the bound, the closing axis itself with a larger normal
uncertainty. The planner then keeps the pairs whose normals lie in each other's friction cones
(the antipodal margin of :mod:`quality`) and checks the hand against the bound, the other objects
and the table.
"""

from __future__ import annotations

import math

import numpy as np

from ..types import ObjectEstimate
from . import gripper
from .candidate_type import PALM_CLEARANCE_M, Candidate, frame_quat

#: Points within this distance (m) of a finger's sides count as in its sweep.
SWEEP_MARGIN_M = 0.003
#: Seen points within this distance (m) of a contact give its normal.
NORMAL_RADIUS_M = 0.004
#: Normal uncertainty (rad) of a contact on the seen surface (depth noise over the patch) and on
#: the hidden side of the bound (the surface there is not seen: any tilt the bound allows).
SEEN_NORMAL_RAD = 0.05
HIDDEN_NORMAL_RAD = 0.15
#: Fewest bound points in the fingers' sweep for a grasp to be sampled.
MIN_SWEEP_POINTS = 6


def _h(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle), 0.0])


def _contact(seen: np.ndarray, normals: np.ndarray, inward: np.ndarray, extreme: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """(point, inward normal, seen?) of one finger's contact at ``extreme``: the seen points near
    it whose normals face the finger (within 60 deg of the closing axis: not the top face at an
    edge), else ``inward``: on the hidden side the bound's outermost plane along the closing axis
    (its slope there is the camera rays', not the object's)."""
    if len(seen):
        d = np.linalg.norm(seen - extreme, axis=1)
        near = (d < NORMAL_RADIUS_M) & (normals @ -inward > 0.5)
        if near.sum() >= 2:
            n = -normals[near].mean(0)
            nn = float(np.linalg.norm(n))
            if nn > 0.3:  # normals that agree (not an edge where two faces meet)
                return seen[near].mean(0), n / nn, True
    return extreme, inward, False


def _pair(est: ObjectEstimate, slab: np.ndarray, y: np.ndarray, seen: np.ndarray, normals: np.ndarray,
          plane: np.ndarray):
    """Width, centre offset along ``y``, contacts and normal uncertainty of the slab's extremes;
    the seen points considered are those in ``plane`` (a boolean mask over ``seen``)."""
    a = slab @ y
    i_lo, i_hi = int(np.argmin(a)), int(np.argmax(a))
    width = float(a[i_hi] - a[i_lo])
    if width < 0.004:
        return None
    s_pts, s_nrm = seen[plane], normals[plane]
    p_hi, n_hi, seen_hi = _contact(s_pts, s_nrm, -y, slab[i_hi])
    p_lo, n_lo, seen_lo = _contact(s_pts, s_nrm, y, slab[i_lo])
    base = math.asin(min(1.0, est.uncertainty_m / max(width / 2, 1e-3)))
    unc = base + max(SEEN_NORMAL_RAD if seen_hi else HIDDEN_NORMAL_RAD,
                     SEEN_NORMAL_RAD if seen_lo else HIDDEN_NORMAL_RAD)
    # The fingers are parallel pads: both contacts are on one line along the closing axis (through
    # the middle of the two patches), each where the bound ends along it.
    m = 0.5 * (p_hi + p_lo)
    p_hi = m + (a[i_hi] - m @ y) * y
    p_lo = m + (a[i_lo] - m @ y) * y
    return width, 0.5 * (a[i_hi] + a[i_lo]), [(p_hi, n_hi), (p_lo, n_lo)], unc


def cloud_candidates(est: ObjectEstimate, depth_m: float, base_xy: np.ndarray) -> list[Candidate]:
    """Top and side candidates sampled on ``est.features['bound']`` (see the module docstring);
    ``depth_m``: the top grasps' depth below the bound's top (also half the height is tried)."""
    f = est.features
    bound = np.asarray(f["bound"], dtype=float)
    seen = np.asarray(f.get("points", bound), dtype=float)
    normals = np.asarray(f.get("normals", np.zeros_like(seen)), dtype=float)
    if len(bound) < MIN_SWEEP_POINTS:
        return []
    s = est.support_z_m
    top = float(bound[:, 2].max())
    h = top - s
    c = np.array(est.position_m[:2])
    out: list[Candidate] = []
    down = np.array([0.0, 0.0, -1.0])
    lowest_tcp = s + gripper.FINGERTIP_BEYOND_TCP_M + 0.006
    depths = sorted({round(min(depth_m, 0.8 * h), 4), round(0.5 * h, 4)})
    for k in range(12):
        yaw = k * math.pi / 12
        y, x = _h(yaw), _h(yaw + math.pi / 2)
        bx = (bound[:, :2] - c) @ x[:2]
        sx = (seen[:, :2] - c) @ x[:2]
        lo, hi = float(bx.min()), float(bx.max())
        offs = [0.5 * (lo + hi)]
        if hi - lo > 0.05:
            offs += [0.5 * (lo + hi) - 0.25 * (hi - lo), 0.5 * (lo + hi) + 0.25 * (hi - lo)]
        for off in offs:
            band = np.abs(bx - off) < gripper.FINGER_HALF_X + SWEEP_MARGIN_M
            sband = np.abs(sx - off) < gripper.FINGER_HALF_X + SWEEP_MARGIN_M
            for d in depths:
                z = max(top - d, lowest_tcp)
                tip = z - gripper.FINGERTIP_BEYOND_TCP_M
                slab = bound[band & (bound[:, 2] >= tip - SWEEP_MARGIN_M)]
                if len(slab) < MIN_SWEEP_POINTS:
                    continue
                plane = sband & (seen[:, 2] >= tip - SWEEP_MARGIN_M)
                got = _pair(est, slab, y, seen, normals, plane)
                if got is None:
                    continue
                width, mid, contacts, unc = got
                pos = np.array([c[0], c[1], z]) + off * x
                pos[:2] += (mid - float(pos[:2] @ y[:2])) * y[:2]
                for flip in (1.0, -1.0):
                    yy = flip * y
                    out.append(Candidate("top", pos.copy(), frame_quat(down, yy), down, yy, width, contacts, unc,
                                         f"top cloud yaw {math.degrees(yaw):.0f} off {off:+.3f} depth {d:.3f}"))
    # Side grasps: the palm spans +-0.036 m vertically, so the TCP must be that high above the support.
    z_lo, z_hi = s + 0.036 + 0.006, top - 0.015
    if z_hi >= z_lo:
        radial = math.atan2(c[1] - base_xy[1], c[0] - base_xy[0])
        for zt in sorted({round(z_lo, 4), round(0.5 * (z_lo + z_hi), 4), round(z_hi, 4)}):
            band = np.abs(bound[:, 2] - zt) < gripper.FINGER_HALF_X + SWEEP_MARGIN_M
            sband = np.abs(seen[:, 2] - zt) < gripper.FINGER_HALF_X + SWEEP_MARGIN_M
            if band.sum() < MIN_SWEEP_POINTS:
                continue
            for daz in (-60, -30, 0, 30, 60):
                th = radial + math.radians(daz)
                a, y = _h(th), _h(th + math.pi / 2)
                along = bound[band] @ a
                near, far = float(along.min()), float(along.max())
                reach_m = min(0.5 * (near + far), near + PALM_CLEARANCE_M - 0.002)
                slab = bound[band][along <= reach_m + gripper.FINGERTIP_BEYOND_TCP_M]
                plane = sband & (seen @ a <= reach_m + gripper.FINGERTIP_BEYOND_TCP_M)
                if len(slab) < MIN_SWEEP_POINTS:
                    continue
                got = _pair(est, slab, y, seen, normals, plane)
                if got is None:
                    continue
                width, mid, contacts, unc = got
                pos = np.array([c[0], c[1], zt])
                pos += (reach_m - float(pos @ a)) * a + (mid - float(pos @ y)) * y
                for flip in (1.0, -1.0):
                    yy = flip * y
                    out.append(Candidate("side", pos.copy(), frame_quat(a, yy), a, yy, width, contacts, unc,
                                         f"side cloud az {daz:+d} z {zt - s:.3f}"))
    return out
