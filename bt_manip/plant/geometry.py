"""Small rigid-body helpers on numpy arrays; quaternions are (x, y, z, w) as pybullet uses."""

from __future__ import annotations

import math

import numpy as np


def cross3(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, bit for bit (numpy computes each component as the same two
    products and one difference), at a tenth of its cost."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(m) -> np.ndarray:
    m = np.asarray(m, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def quat_angle(q1, q2) -> float:
    """Rotation angle (rad) between two orientations."""
    d = abs(float(np.dot(q1, q2)))
    return 2.0 * math.acos(min(1.0, d))


def slerp(q1, q2, u: float) -> np.ndarray:
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    d = float(np.dot(q1, q2))
    if d < 0:
        q2, d = -q2, -d
    if d > 0.9995:
        q = q1 + u * (q2 - q1)
        return q / np.linalg.norm(q)
    th = math.acos(d)
    s = math.sin(th)
    return (math.sin((1 - u) * th) * q1 + math.sin(u * th) * q2) / s


class SlerpPath:
    """``slerp(q1, q2, u)`` for fixed ends and many ``u``, bit for bit: the parts that do not depend
    on ``u`` (the dot product, the angle, its sine) are computed once."""

    def __init__(self, q1, q2):
        q1 = np.asarray(q1, dtype=float)
        q2 = np.asarray(q2, dtype=float)
        d = float(np.dot(q1, q2))
        if d < 0:
            q2, d = -q2, -d
        self.q1, self.q2 = q1, q2
        self.linear = d > 0.9995
        if self.linear:
            self.dq = q2 - q1
        else:
            self.th = math.acos(d)
            self.s = math.sin(self.th)

    def __call__(self, u: float) -> np.ndarray:
        if self.linear:
            q = self.q1 + u * self.dq
            # np.linalg.norm of a real vector is sqrt(x.dot(x)): the same value, without its checks
            return q / math.sqrt(q.dot(q))
        th = self.th
        return (math.sin((1 - u) * th) * self.q1 + math.sin(u * th) * self.q2) / self.s


def yaw_of(q) -> float:
    m = quat_to_matrix(q)
    return math.atan2(m[1, 0], m[0, 0])


def quat_from_yaw(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def top_down_quat(closing_yaw: float) -> np.ndarray:
    """Gripper pointing straight down, fingers closing along the horizontal direction ``closing_yaw``.

    The Panda hand closes along its y axis and approaches along its z axis.
    """
    y = np.array([math.cos(closing_yaw), math.sin(closing_yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    x = cross3(y, z)
    return matrix_to_quat(np.column_stack([x, y, z]))


def wrap_half_turn(angle: float) -> float:
    """A closing direction is the same after a half turn: map to (-pi/2, pi/2]."""
    a = (angle + math.pi / 2) % math.pi - math.pi / 2
    return a if a > -math.pi / 2 else a + math.pi
