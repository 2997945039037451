"""The Panda hand as boxes in the TCP frame (z: approach, towards the fingertips; y: closing axis).

Measured from the collision shapes' bounding boxes with the fingers open: the palm spans
x +-0.036, y +-0.106 and reaches to 0.035 m behind the TCP; each finger is about 0.029 m wide (x),
0.02 m thick, and runs from 0.05 m behind the TCP to 0.012 m beyond it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..plant.geometry import quat_to_matrix

PALM = (np.array([-0.036, -0.106, -0.135]), np.array([0.036, 0.106, -0.035]))
FINGER_HALF_X = 0.0145
FINGER_THICK = 0.02
FINGER_Z = (-0.05, 0.012)
FINGERTIP_BEYOND_TCP_M = FINGER_Z[1]


def boxes(opening_m: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(low, high) corners of the palm and both fingers in the TCP frame for an opening."""
    h = opening_m / 2
    left = (np.array([-FINGER_HALF_X, h, FINGER_Z[0]]), np.array([FINGER_HALF_X, h + FINGER_THICK, FINGER_Z[1]]))
    right = (np.array([-FINGER_HALF_X, -h - FINGER_THICK, FINGER_Z[0]]), np.array([FINGER_HALF_X, -h, FINGER_Z[1]]))
    return [PALM, left, right]


def corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


@lru_cache(maxsize=64)
def _hand_corners(opening_m: float) -> np.ndarray:
    pts = np.vstack([corners(lo, hi) for lo, hi in boxes(opening_m)])
    pts.setflags(write=False)  # shared between calls
    return pts


def lowest_point_z(pos, orn, opening_m: float) -> float:
    """World height of the lowest corner of the hand at a TCP pose."""
    R = quat_to_matrix(orn)
    pts = _hand_corners(float(opening_m))
    return float(np.min((pts @ R.T)[:, 2] + pos[2]))


def points_inside(points: np.ndarray, pos, orn, opening_m: float, margin_m: float = 0.005) -> int:
    """How many world points lie inside the hand (boxes grown by ``margin_m``) at a TCP pose."""
    if len(points) == 0:
        return 0
    R = quat_to_matrix(orn)
    loc = (points - np.asarray(pos)) @ R  # world -> TCP frame
    n = 0
    for lo, hi in boxes(opening_m):
        inside = np.all((loc >= lo - margin_m) & (loc <= hi + margin_m), axis=1)
        n += int(inside.sum())
    return n
