"""Shape fits to an object's points: upright cylinder, oriented box, mug (body and handle), tray.

Cylinders and boxes are fitted by robust least squares on a signed distance function (SDF): every
visible point lies on the surface of the solid, so its signed distance should be zero. The bottom
of the solid rests on the support height (from the table's points), the rest is free: centre,
radius or half extents, yaw, and top height. ``scipy.optimize.least_squares`` with a soft-L1 loss
keeps outliers (edge pixels, a mug's handle) from pulling the fit; its Jacobian gives the
statistical covariance of the estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import ConvexHull, QhullError, cKDTree


@dataclass
class Fit:
    """A fitted shape: world centre of its bounding volume, yaw, size, residual and covariance."""

    model: str  # 'cylinder' | 'box' | 'mug' | 'container'
    center_m: np.ndarray  # (3,)
    yaw_rad: float
    size_m: dict[str, float]
    rms_m: float  # RMS signed distance of the inlier points
    position_std_m: float  # statistical std of the horizontal centre
    yaw_std_rad: float = 0.0
    n_points: int = 0
    features: dict = field(default_factory=dict)
    #: Share of the points within 3 scales of the fitted surface: a model that leaves many points
    #: unexplained does not describe the object (see ``detector.MIN_EXPLAINED``).
    explained: float = 1.0


def _cov_std(res, n_params: int, scale_m: float, prior_std: np.ndarray) -> np.ndarray:
    """Per-parameter std from the least-squares Jacobian (Gauss-Newton covariance of the inliers),
    regularised by a prior of ``prior_std`` per parameter.

    The information of the points (``J^T J / s^2``) plus that of the prior (``1 / prior_std^2``) is
    always positive definite, so the covariance never goes singular: a direction the points do not
    constrain (a box side hidden from the camera) gets the prior's spread, which is the points'
    own extent, never more.
    """
    inl = np.abs(res.fun) < 3 * scale_m
    J = res.jac[inl] if inl.sum() > n_params else res.jac
    f = res.fun[inl] if inl.sum() > n_params else res.fun
    dof = max(1, J.shape[0] - n_params)
    # The noise floor (scale_m / 10) keeps a perfect fit (zero residual) from claiming zero spread.
    s2 = max(float(np.sum(f ** 2) / dof), (0.1 * scale_m) ** 2)
    info = J.T @ J / s2 + np.diag(1.0 / np.asarray(prior_std, dtype=float) ** 2)
    cov = np.linalg.inv(info)
    return np.sqrt(np.clip(np.diag(cov), 0, None))


def explained_share(res, scale_m: float, n_points: int) -> float:
    """Share of the first ``n_points`` residuals within 3 ``scale_m`` of the fitted surface."""
    return float(np.mean(np.abs(res.fun[:n_points]) < 3 * scale_m)) if n_points else 0.0


def _spread(pts: np.ndarray) -> float:
    """Horizontal extent of the points (m), at least 1 cm: the prior spread of a position."""
    return max(0.01, float(np.max(np.ptp(pts[:, :2], axis=0))))


# -- cylinder ----------------------------------------------------------------------------------
def cylinder_sdf(theta: np.ndarray, pts: np.ndarray) -> np.ndarray:
    cx, cy, r, top = theta
    dr = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) - r
    dt = pts[:, 2] - top
    outside = (dr > 0) & (dt > 0)
    return np.where(outside, np.hypot(np.maximum(dr, 0), np.maximum(dt, 0)), np.maximum(dr, dt))


def fit_cylinder(pts: np.ndarray, support_z: float, scale_m: float = 0.0015) -> Fit:
    """Upright solid cylinder standing on ``support_z``: centre, radius, height."""
    top0 = float(np.percentile(pts[:, 2], 98))
    top_pts = pts[pts[:, 2] > top0 - 0.008]
    c0 = np.median(top_pts[:, :2], axis=0) if len(top_pts) >= 5 else np.median(pts[:, :2], axis=0)
    r0 = float(np.percentile(np.hypot(pts[:, 0] - c0[0], pts[:, 1] - c0[1]), 90))
    theta0 = np.array([c0[0], c0[1], max(r0, 0.006), top0])
    res = least_squares(cylinder_sdf, theta0, args=(pts,), loss="soft_l1", f_scale=scale_m,
                        bounds=([-np.inf, -np.inf, 0.003, support_z + 0.005], [np.inf, np.inf, 0.5, np.inf]))
    cx, cy, r, top = res.x
    sp = _spread(pts)
    std = _cov_std(res, 4, scale_m, np.array([sp, sp, sp, max(0.01, float(np.ptp(pts[:, 2])))]))
    inl = np.abs(res.fun) < 3 * scale_m
    rms = float(np.sqrt(np.mean(res.fun[inl] ** 2))) if inl.any() else float("nan")
    h = float(top - support_z)
    return Fit("cylinder", np.array([cx, cy, support_z + h / 2]), 0.0,
               {"radius_m": float(r), "height_m": h}, rms, float(math.hypot(std[0], std[1])),
               0.0, len(pts), {"radius_std_m": float(std[2]), "top_std_m": float(std[3])},
               explained_share(res, scale_m, len(pts)))


# -- box ---------------------------------------------------------------------------------------
def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def min_area_rect(xy: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Minimum-area enclosing rectangle of 2-D points: (centre, yaw of its x side, half extents)."""
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        hull = xy
    best = None
    for i in range(len(hull)):
        e = hull[(i + 1) % len(hull)] - hull[i]
        if np.hypot(*e) < 1e-9:
            continue
        yaw = math.atan2(e[1], e[0])
        loc = hull @ _rot(yaw)  # rows: points in the rectangle frame
        lo, hi = loc.min(0), loc.max(0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0]:
            best = (area, yaw, lo, hi)
    if best is None:
        return xy.mean(0), 0.0, np.array([0.005, 0.005])
    _, yaw, lo, hi = best
    centre = _rot(yaw) @ ((lo + hi) / 2)
    return centre, yaw, (hi - lo) / 2


def box_sdf(theta: np.ndarray, pts: np.ndarray, support_z: float) -> np.ndarray:
    cx, cy, yaw, hx, hy, top = theta
    hz = (top - support_z) / 2
    cz = (top + support_z) / 2
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
    q = np.stack([np.abs(c * dx + s * dy) - hx, np.abs(-s * dx + c * dy) - hy, np.abs(pts[:, 2] - cz) - hz], 1)
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)


def rect_sdf(theta: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Signed distance of 2-D points to the outline of the box's footprint (theta as box_sdf's)."""
    cx, cy, yaw, hx, hy = theta[:5]
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = xy[:, 0] - cx, xy[:, 1] - cy
    q = np.stack([np.abs(c * dx + s * dy) - hx, np.abs(-s * dx + c * dy) - hy], 1)
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)


def outline_points(xy: np.ndarray, edge_m: float) -> np.ndarray:
    """The points of a 2-D set within ``edge_m`` of its convex hull's boundary."""
    try:
        eq = ConvexHull(xy).equations  # a.x + b <= 0 inside
    except (QhullError, ValueError):
        return xy[:0]
    depth = np.min(-(xy @ eq[:, :2].T + eq[:, 2]), axis=1)
    return xy[depth < edge_m]


def wrap_quarter(yaw: float, hx: float, hy: float) -> tuple[float, float, float]:
    """A box's yaw is defined up to a quarter turn (x and y swapped): map it to [-pi/4, pi/4)."""
    k = math.floor((yaw + math.pi / 4) / (math.pi / 2))
    w = yaw - k * math.pi / 2
    return (w, hy, hx) if k % 2 else (w, hx, hy)


def long_side_yaw(yaw: float, hx: float, hy: float) -> tuple[float, float, float]:
    """The box frame whose x axis is the long side, its yaw in [-pi/2, pi/2): unique modulo pi
    (a box is symmetric under a half turn) except for a square footprint."""
    if hy > hx:
        yaw, hx, hy = yaw + math.pi / 2, hy, hx
    w = (yaw + math.pi / 2) % math.pi - math.pi / 2
    return w, hx, hy


def fit_box(pts: np.ndarray, support_z: float, scale_m: float = 0.0015, edge_m: float = 0.002,
            not_outline: np.ndarray | None = None) -> Fit:
    """Oriented box resting on ``support_z``: centre, yaw, extents; x is the long side.

    The visible faces alone leave a hidden side free (the far side of a box seen on one face moves
    with its width: a direction of zero information). The top face is seen whole from above, so
    its outline (the top points within ``edge_m``, about a pixel, of their hull) also lies on the
    box's footprint rectangle: those residuals pin every side, except where the outline is a
    nearer object's edge: outline points within 2 ``edge_m`` of ``not_outline`` (the hidden edge's
    points) are left out, and a side seen only there stays free (a large uncertainty).
    """
    top0 = float(np.percentile(pts[:, 2], 98))
    top_pts = pts[pts[:, 2] > top0 - 0.006]
    base = top_pts if len(top_pts) >= 10 else pts
    c0, yaw0, half0 = min_area_rect(base[:, :2])
    rim = outline_points(base[:, :2], edge_m) if len(top_pts) >= 10 else pts[:0, :2]
    if not_outline is not None and len(not_outline) and len(rim):
        d, _ = cKDTree(not_outline[:, :2]).query(rim, k=1)
        rim = rim[d > 2 * edge_m]
    theta0 = np.array([c0[0], c0[1], yaw0, max(half0[0], 0.004), max(half0[1], 0.004), top0])

    # The outermost pixels that see the top lie within a pixel inside its edge, half a pixel on
    # average: the outline sits that far inside the footprint.
    def resid(theta):
        return np.concatenate([box_sdf(theta, pts, support_z), rect_sdf(theta, rim) + 0.5 * edge_m])

    res = least_squares(resid, theta0, loss="soft_l1", f_scale=scale_m,
                        bounds=([-np.inf, -np.inf, -np.inf, 0.002, 0.002, support_z + 0.005],
                                [np.inf, np.inf, np.inf, 0.5, 0.5, np.inf]))
    cx, cy, yaw, hx, hy, top = res.x
    sp = _spread(pts)
    std = _cov_std(res, 6, scale_m, np.array([sp, sp, math.pi / 4, sp, sp, max(0.01, float(np.ptp(pts[:, 2])))]))
    w, hx, hy = long_side_yaw(yaw, hx, hy)
    inl = np.abs(res.fun[:len(pts)]) < 3 * scale_m
    rms = float(np.sqrt(np.mean(res.fun[:len(pts)][inl] ** 2))) if inl.any() else float("nan")
    h = float(top - support_z)
    return Fit("box", np.array([cx, cy, support_z + h / 2]), float(w),
               {"x_m": float(2 * hx), "y_m": float(2 * hy), "z_m": h}, rms,
               float(math.hypot(std[0], std[1])), float(std[2]), len(pts), {"outline_points": int(len(rim))},
               explained_share(res, scale_m, len(pts)))


# -- sphere ------------------------------------------------------------------------------------
def fit_sphere(pts: np.ndarray, support_z: float, scale_m: float = 0.0015) -> Fit:
    """A ball resting on ``support_z``: centre (x, y) and radius; its centre is one radius up.

    ``size_m`` gives the radius and height, and the bounding box (x_m, y_m, z_m) for code that
    treats every estimate as a box.
    """
    c0 = np.median(pts[:, :2], axis=0)
    r0 = max(0.005, 0.5 * float(np.percentile(pts[:, 2], 99) - support_z))

    def resid(theta):
        cx, cy, r = theta
        return np.linalg.norm(pts - np.array([cx, cy, support_z + r]), axis=1) - r

    res = least_squares(resid, np.array([c0[0], c0[1], r0]), loss="soft_l1", f_scale=scale_m,
                        bounds=([-np.inf, -np.inf, 0.003], [np.inf, np.inf, 0.3]))
    cx, cy, r = res.x
    sp = _spread(pts)
    std = _cov_std(res, 3, scale_m, np.array([sp, sp, sp]))
    inl = np.abs(res.fun) < 3 * scale_m
    rms = float(np.sqrt(np.mean(res.fun[inl] ** 2))) if inl.any() else float("nan")
    r = float(r)
    return Fit("sphere", np.array([cx, cy, support_z + r]), 0.0,
               {"radius_m": r, "height_m": 2 * r, "x_m": 2 * r, "y_m": 2 * r, "z_m": 2 * r}, rms,
               float(math.hypot(std[0], std[1])), 0.0, len(pts), {"radius_std_m": float(std[2])},
               explained_share(res, scale_m, len(pts)))


# -- mug ---------------------------------------------------------------------------------------
#: Half-angle of the wall sector around the handle left out of the body fit (rad).
HANDLE_SECTOR_RAD = math.radians(50.0)


def fit_mug(pts: np.ndarray, support_z: float) -> Fit:
    """A mug: an upright cylindrical body, and a handle found as the points outside the body.

    The body is open at the top: points seen through the opening (inside the rim, below it) and
    the handle's points are left out of the body fit, iteratively. ``yaw_rad`` is the yaw of the mug
    frame whose +y axis points from the body axis to the handle. Features: ``handle_dir`` (unit
    xy), ``handle_reach_m`` (outermost handle radius from the axis), ``handle_top_z_m``,
    ``handle_width_m`` (thickness across the handle), ``handle_points``.
    """
    # The rim (the highest points) is a ring seen whole from above: its centroid starts the axis.
    top = float(np.percentile(pts[:, 2], 99))
    rim = pts[pts[:, 2] > top - 0.004]
    c = np.median(rim[:, :2], axis=0) if len(rim) >= 8 else np.median(pts[:, :2], axis=0)
    rad = np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1])
    r = float(np.percentile(rim_r, 90)) if len(rim_r := rad[pts[:, 2] > top - 0.004]) >= 8 else float(np.median(rad))
    body = None
    for _ in range(4):
        # Outer wall and rim only: not what is seen through the opening, not the handle.
        cavity = (rad < r - 0.0025) & (pts[:, 2] < top - 0.004)
        keep = ~cavity & (rad < r + 0.004)
        # Nor the wall where the handle joins it: with the handle toward the camera, its roots lie
        # within the band above and pulled the body toward the handle, further at each round
        # (measured: 21 mm off, radius 62 mm for 41). The points clearly outside the body give
        # the handle's direction; the wall within HANDLE_SECTOR_RAD of it is left out.
        out = (rad > r + 0.006) & (pts[:, 2] > support_z + 0.005)
        if out.sum() >= 8:
            d = pts[:, :2] - c
            m = (d[out] / rad[out, None]).mean(0)
            m = m / max(float(np.linalg.norm(m)), 1e-9)
            keep &= (d @ m) <= math.cos(HANDLE_SECTOR_RAD) * rad
        if keep.sum() < 20:
            break
        body = fit_cylinder(pts[keep], support_z, scale_m=0.001)
        c, r = body.center_m[:2], body.size_m["radius_m"]
        top = support_z + body.size_m["height_m"]
        rad = np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1])
    if body is None:
        body = fit_cylinder(pts, support_z, scale_m=0.001)
    c = body.center_m[:2]
    r = body.size_m["radius_m"]
    d = pts[:, :2] - c
    rad = np.hypot(d[:, 0], d[:, 1])
    handle = pts[(rad > r + 0.005) & (pts[:, 2] > support_z + 0.005)]
    feats: dict = {"handle_points": int(len(handle))}
    yaw = 0.0
    if len(handle) >= 8:
        # The top of the handle is seen whole from above (its sides may be half hidden): its
        # points give the handle's direction without a one-sided bias.
        htop = float(np.percentile(handle[:, 2], 97))
        upper = handle[handle[:, 2] > htop - 0.004]
        src = upper if len(upper) >= 5 else handle
        u = src[:, :2] - c
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        m = u.mean(0)
        hdir = m / max(np.linalg.norm(m), 1e-9)
        hd = handle[:, :2] - c
        along = hd @ hdir
        across = hd @ np.array([-hdir[1], hdir[0]])
        yaw = math.atan2(hdir[1], hdir[0]) - math.pi / 2
        ang_spread = float(np.std(np.arctan2(across, along)))
        feats.update({
            "handle_dir": (float(hdir[0]), float(hdir[1])),
            "handle_reach_m": float(np.percentile(along, 97)),
            "handle_top_z_m": float(np.percentile(handle[:, 2], 97)),
            "handle_width_m": float(np.percentile(across, 95) - np.percentile(across, 5)),
            "handle_yaw_std_rad": float(ang_spread / math.sqrt(len(handle))),
        })
    body.model = "mug"
    body.yaw_rad = float(math.atan2(math.sin(yaw), math.cos(yaw)))
    body.yaw_std_rad = float(feats.get("handle_yaw_std_rad", math.inf))
    body.features.update(feats)
    return body


# -- container ---------------------------------------------------------------------------------
def fit_container(pts: np.ndarray, support_z: float) -> Fit:
    """A tray: the rim's oriented rectangle, and the height of its floor inside.

    Features: ``floor_z_m`` (floor height, m), ``inner_half_m`` (half extents of the flat floor).
    """
    top = float(np.percentile(pts[:, 2], 99))
    c, yaw, half = min_area_rect(pts[:, :2])
    loc = (pts[:, :2] - c) @ _rot(yaw)
    inner = pts[(np.abs(loc[:, 0]) < 0.5 * half[0]) & (np.abs(loc[:, 1]) < 0.5 * half[1])]
    floor = float(np.median(inner[:, 2])) if len(inner) >= 10 else support_z
    # The flat floor: points within 4 mm of the floor height.
    flat = pts[np.abs(pts[:, 2] - floor) < 0.004]
    if len(flat) >= 10:
        fl = (flat[:, :2] - c) @ _rot(yaw)
        inner_half = np.percentile(np.abs(fl), 98, axis=0)
    else:
        inner_half = 0.7 * half
    w, hx, hy = wrap_quarter(yaw, float(half[0]), float(half[1]))
    _, ix, iy = wrap_quarter(yaw, float(inner_half[0]), float(inner_half[1]))
    return Fit("container", np.array([c[0], c[1], (top + support_z) / 2]), float(w),
               {"x_m": 2 * hx, "y_m": 2 * hy, "z_m": float(top - support_z)},
               0.0, 0.0, 0.0, len(pts), {"floor_z_m": floor, "inner_half_m": (ix, iy)})
