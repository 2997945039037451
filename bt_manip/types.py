"""Values that skills pass to each other through the blackboard."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass(frozen=True)
class ObjectEstimate:
    """What perception knows about one object: pose, shape and size, with an uncertainty.

    ``uncertainty_m`` is the expected error of the horizontal position (about one standard
    deviation, statistical and model error together); ``yaw_uncertainty_rad`` the same for yaw.
    """

    name: str
    shape: str  # fitted model: 'cylinder' | 'box' | 'mug' | 'container'
    position_m: tuple[float, float, float]  # centre of the object's bounding volume (world)
    yaw_rad: float  # box: yaw of its x side; mug: yaw of the frame whose +y points to the handle
    size_m: dict[str, float]  # cylinder/mug: radius_m, height_m; box/container: x_m, y_m, z_m
    uncertainty_m: float
    source: str  # 'camera'
    support_z_m: float  # height of the surface it stands on
    category: str = ""  # what the segmentation called it: cup, bottle, box, mug, tray
    yaw_uncertainty_rad: float = 0.0
    n_points: int = 0
    features: dict = field(default_factory=dict)  # model-specific: the mug's handle, the tray's floor
    sim_time_s: float = 0.0

    @property
    def height_m(self) -> float:
        return float(self.size_m.get("height_m", self.size_m.get("z_m", 0.0)))

    @property
    def top_z_m(self) -> float:
        return self.position_m[2] + self.height_m / 2

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Grasp:
    """One grasp: TCP pose at the grasp, opening width, approach direction and a quality score."""

    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    width_m: float  # object width between the fingers
    approach_dir: tuple[float, float, float]  # unit vector the TCP travels along to reach the grasp
    quality: float
    kind: str  # 'top', 'side', 'handle'
    object: str
    reachable: bool | None = None
    meta: dict = field(default_factory=dict)

    def pos(self) -> np.ndarray:
        return np.array(self.position_m)

    def orn(self) -> np.ndarray:
        return np.array(self.orientation_xyzw)

    def pregrasp(self, standoff_m: float) -> np.ndarray:
        return self.pos() - standoff_m * np.array(self.approach_dir)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PlaceTarget:
    """Where to put a held object: its bottom centre on a surface, and optionally its yaw."""

    position_m: tuple[float, float, float]  # (x, y) of the object's centre, z of the surface
    yaw_rad: float | None = None
    container: str | None = None
    closing_yaw_rad: float | None = None  # yaw of the fingers' closing axis wanted there (mod pi)
    clearance_m: float = 0.0  # free space around the object's footprint at this spot
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)
