"""Model-free estimates: the segmented point cloud with normals, and a conservative bound.

A camera sees the faces of an object that look towards it; behind them the object may extend
anywhere in the shadow those faces cast along the camera's rays, down to the support. The
**bound** is that shadow sampled as points: every seen point, and the ray beyond it from the
camera continued down to the support surface, but no further than ``SHADOW_REACH_M``
horizontally from the seen point. It is never smaller than what was seen; a hand that keeps
clear of it keeps clear of the object if the hidden side does not overhang the seen outline
by more than that reach (a wall under a seen top edge does not; the hidden lower half of a ball
or a lying cylinder of radius r overhangs by r (1 - sin e) for a camera elevation e, 4 mm for
r = 30 mm at the default camera's 58 deg; an irregular object more: at a 6 mm reach a duck's
hidden side stuck out 6.6 mm, at 12 mm none did in the tests). The whole shadow would be exact
about what is hidden, but its length (0.6 x the height at 58 deg) makes every object look too
wide to grasp across the camera's line of sight.

Normals come from the depth image: the cross product of the central differences of the
back-projected pixel grid, turned to face the camera, taken only where both neighbours in each
direction belong to the same instance (edge pixels get no normal and are left out of the cloud).
"""

from __future__ import annotations

import math

import numpy as np

from ..plant.camera import Frame

#: Height step (m) at which each shadow ray is sampled between its seen point and the support.
SHADOW_STEP_M = 0.004
#: Largest horizontal distance (m) a shadow ray is followed beyond its seen point (see above).
SHADOW_REACH_M = 0.012
#: At most this many seen points are kept in an estimate (a stride over the pixels).
MAX_CLOUD_POINTS = 700


def grid_points(frame: Frame, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points of the bounding rectangle of ``mask`` (H', W', 3), its mask, and its origin (v, u).

    The same pixel convention as :func:`bt_manip.perception.points.backproject`.
    """
    vs, us = np.nonzero(mask)
    v0, v1, u0, u1 = vs.min(), vs.max() + 1, us.min(), us.max() + 1
    z = frame.depth_m[v0:v1, u0:u1].astype(np.float64)
    m = mask[v0:v1, u0:u1] & np.isfinite(z) & (z > 0)
    vv, uu = np.mgrid[v0:v1, u0:u1]
    K = frame.K
    x = (uu - K[0, 2]) / K[0, 0] * z
    y = (vv + 1.0 - K[1, 2]) / K[1, 1] * z
    cam = np.stack([x, y, z, np.ones_like(z)], axis=-1)
    world = cam @ frame.world_from_camera.T
    return world[..., :3], m, np.array([v0, u0])


def cloud_with_normals(frame: Frame, mask: np.ndarray, step: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) and unit outward normals (N, 3) of the instance's pixels that have both.

    ``step``: the pixel offset of the central differences (2 smooths the depth noise over a
    5-pixel cross).
    """
    P, m, _ = grid_points(frame, mask)
    H, W = m.shape
    if H <= 2 * step or W <= 2 * step:
        return np.zeros((0, 3)), np.zeros((0, 3))
    c = (slice(step, H - step), slice(step, W - step))
    ok = (m[c] & m[2 * step:, step:W - step] & m[:H - 2 * step, step:W - step]
          & m[step:H - step, 2 * step:] & m[step:H - step, :W - 2 * step])
    du = P[step:H - step, 2 * step:] - P[step:H - step, :W - 2 * step]
    dv = P[2 * step:, step:W - step] - P[:H - 2 * step, step:W - step]
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1)
    ok &= norm > 1e-12
    pts, n, norm = P[c][ok], n[ok], norm[ok]
    n = n / norm[:, None]
    cam = frame.world_from_camera[:3, 3]
    flip = np.einsum("ij,ij->i", n, cam - pts) < 0
    n[flip] *= -1.0
    return pts, n


def shadow_bound(pts: np.ndarray, cam: np.ndarray, support_z: float, step_m: float = SHADOW_STEP_M,
                 reach_m: float = SHADOW_REACH_M) -> np.ndarray:
    """The seen points and their shadows: each camera ray continued beyond its point down to the
    support (no further than ``reach_m`` horizontally), sampled every ``step_m`` of height, then
    straight down to the support from where the ray stops."""
    if len(pts) == 0:
        return pts
    d = pts - cam
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    drop = np.maximum(pts[:, 2] - (support_z + 0.001), 0.0)
    # Height a ray descends over reach_m of horizontal travel; below that it goes straight down.
    slope = -d[:, 2] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-6)
    ray_drop = np.minimum(drop, reach_m * slope)
    k_max = int(math.ceil(float(drop.max()) / step_m)) if len(drop) else 0
    out = [pts]
    dz = np.minimum(d[:, 2], -1e-3)  # every ray from the camera above the table goes down
    for k in range(1, k_max + 1):
        h = np.minimum(k * step_m, drop)
        keep = (k - 1) * step_m < drop  # rays not yet at the support
        if not keep.any():
            break
        hr = np.minimum(h[keep], ray_drop[keep])
        t = hr / -dz[keep]
        q = pts[keep] + t[:, None] * d[keep]
        q[:, 2] = pts[keep, 2] - h[keep]
        out.append(q)
    return np.vstack(out)


def subsample(n: int, limit: int) -> np.ndarray:
    """Indices of an even stride of at most ``limit`` of ``n`` items."""
    if n <= limit:
        return np.arange(n)
    return np.linspace(0, n - 1, limit).round().astype(int)


def sphere_surface(center: np.ndarray, r: float, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points evenly over a sphere (a Fibonacci lattice) and their outward normals."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    th = math.pi * (1 + 5 ** 0.5) * i
    u = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], 1)
    return center + r * u, u
