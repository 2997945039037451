"""One grasp candidate (a TCP frame, the width between the fingers, the two contacts) and the frame
it is built in; shared by the shape-model generators (:mod:`.candidates`) and the point-cloud
sampler (:mod:`.cloud`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..plant.geometry import cross3, matrix_to_quat

#: Usable finger length before the palm touches the object (m): the palm is 0.035 m behind the TCP.
PALM_CLEARANCE_M = 0.032


@dataclass
class Candidate:
    kind: str  # 'top' | 'side' | 'handle'
    pos: np.ndarray  # TCP position (world)
    orn: np.ndarray  # TCP orientation (x, y, z, w)
    approach: np.ndarray  # unit approach direction (TCP z)
    closing: np.ndarray  # unit closing axis (TCP y)
    width_m: float  # object width between the contacts
    contacts: list[tuple[np.ndarray, np.ndarray]]  # (point, inward normal) x 2
    normal_uncertainty_rad: float  # how far perception error may tilt the contact normals
    label: str = ""
    meta: dict = field(default_factory=dict)


def frame_quat(approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    z = approach / np.linalg.norm(approach)
    y = closing - np.dot(closing, z) * z
    y = y / np.linalg.norm(y)
    x = cross3(y, z)
    return matrix_to_quat(np.column_stack([x, y, z]))
