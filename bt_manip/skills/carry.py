"""Where a held object is, from the hand's pose and the grasp it was taken with (no ground truth).

The grasp planner stored the object's bottom centre in the TCP frame (``object_in_tcp_m``) and
its yaw relative to the hand. The fingers centre the object along the closing axis, so that part
of the offset is known well; the rest is as good as the estimate it was planned from.
"""

from __future__ import annotations

import math

import numpy as np

from ..plant.geometry import matrix_to_quat, quat_to_matrix, yaw_of
from ..types import Grasp


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def offset(grasp: Grasp) -> np.ndarray:
    off = np.array(grasp.meta.get("object_in_tcp_m", (0.0, 0.0, 0.0)), dtype=float)
    off[1] = 0.0  # centred between the fingers
    return off


def object_bottom(tcp_pos, tcp_orn, grasp: Grasp) -> np.ndarray:
    """World position of the held object's bottom centre."""
    return np.asarray(tcp_pos) + quat_to_matrix(tcp_orn) @ offset(grasp)


def object_yaw(tcp_orn, grasp: Grasp) -> float:
    return yaw_of(tcp_orn) + float(grasp.meta.get("object_yaw_rel_rad", 0.0))


def tcp_for_object(bottom_target, tcp_orn, grasp: Grasp, yaw_change: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """TCP pose that puts the object's bottom centre at ``bottom_target``, the hand turned about
    the vertical by ``yaw_change`` (the object stays upright)."""
    R = rot_z(yaw_change) @ quat_to_matrix(tcp_orn)
    return np.asarray(bottom_target, dtype=float) - R @ offset(grasp), matrix_to_quat(R)


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
