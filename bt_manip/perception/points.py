"""Depth pixels to world points."""

from __future__ import annotations

import numpy as np

from ..plant.camera import Frame


def backproject(frame: Frame, mask: np.ndarray) -> np.ndarray:
    """World points (N, 3) of the pixels in ``mask`` that have a valid depth.

    Pixel convention of pybullet's tiny renderer (measured: fitting cylinders at known poses left a
    consistent 1.5 mm bias with pixel centres at (u + 0.5, v + 0.5), and < 0.4 mm with this): pixel
    (u, v) shows the ray through image point (u, v + 1), i.e. it samples integer coordinates of an
    image whose rows are counted from the bottom.
    """
    v, u = np.nonzero(mask)
    z = frame.depth_m[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    u, v, z = u[ok], v[ok], z[ok]
    K = frame.K
    x = (u - K[0, 2]) / K[0, 0] * z
    y = (v + 1.0 - K[1, 2]) / K[1, 1] * z
    cam = np.stack([x, y, z, np.ones_like(z)], axis=0)
    return (frame.world_from_camera @ cam)[:3].T


def pixel_footprint_m(frame: Frame, range_m: float) -> float:
    """Size of one pixel on a surface facing the camera at ``range_m`` (m)."""
    return float(range_m / frame.K[0, 0])


def support_height(frame: Frame, near_xy: np.ndarray, radius_m: float = 0.25) -> tuple[float, int]:
    """Height of the table under an object: the median height of the table's points around it.

    Returns (height m, number of table points used); falls back to all table points in view.
    """
    table = [i for i, (_, cat) in frame.labels.items() if cat == "table"]
    if not table:
        return float("nan"), 0
    pts = backproject(frame, np.isin(frame.segmentation, table))
    if len(pts) == 0:
        return float("nan"), 0
    d = np.hypot(pts[:, 0] - near_xy[0], pts[:, 1] - near_xy[1])
    local = pts[d < radius_m]
    use = local if len(local) >= 50 else pts
    return float(np.median(use[:, 2])), int(len(use))
