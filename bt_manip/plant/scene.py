"""Scene files (``sim/*.yaml``): what the plant is built from, validated as strictly as tasks.

A scene names the robot base, the table, and the objects; each object is placed per episode inside a
region the scene declares, with the episode's seeded generator. Values that may be randomised accept
either a number or a ``[low, high]`` range.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import Field, model_validator

from ..errors import TaskError
from ..spec.base import Spec
from ..spec.validate import validate
from ..yamlpos import Doc, load
from .human import HumanSpec

Range = tuple[float, float]
Vec3 = tuple[float, float, float]
Rgba = tuple[float, float, float, float]


def _check_range(r: Range | None, what: str) -> None:
    if r is not None and r[0] > r[1]:
        raise ValueError(f"{what}: low {r[0]} is above high {r[1]}")


class Region(Spec):
    """An axis-aligned rectangle on the table, in world metres."""

    x_m: Range = Field(..., description="[low, high] x range (m).")
    y_m: Range = Field(..., description="[low, high] y range (m).")

    @model_validator(mode="after")
    def _ordered(self) -> "Region":
        _check_range(self.x_m, "x_m")
        _check_range(self.y_m, "y_m")
        return self


class ObjectBase(Spec):
    name: str = Field(..., pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="Object name used by tasks.")
    region: Region | None = Field(None, description="Placement region; the seed picks a point inside.")
    position_m: tuple[float, float] | None = Field(None, description="Fixed (x, y) on the table (m).")
    yaw_rad: float | Range = Field(0.0, description="Yaw (rad), or a [low, high] range.")
    friction: float | Range = Field(1.0, gt=0, description="Lateral friction coefficient.")
    color_rgba: Rgba = (0.85, 0.35, 0.2, 1.0)

    @model_validator(mode="after")
    def _placement(self) -> "ObjectBase":
        if (self.region is None) == (self.position_m is None):
            raise ValueError(f"object '{self.name}': give exactly one of 'region' or 'position_m'")
        if isinstance(self.yaw_rad, tuple):
            _check_range(self.yaw_rad, "yaw_rad")
        if isinstance(self.friction, tuple):
            _check_range(self.friction, "friction")
        return self


class CylinderObject(ObjectBase):
    """An upright cylinder: a cup, a can, a bottle."""

    shape: Literal["cylinder"]
    radius_m: float = Field(..., gt=0.005, le=0.3)
    height_m: float = Field(..., gt=0.005, le=0.6)
    mass_kg: float | Range = Field(..., description="Mass (kg), or a [low, high] range.")

    def footprint_radius_m(self) -> float:
        return self.radius_m


class BoxObject(ObjectBase):
    """A box resting on its largest face."""

    shape: Literal["box"]
    size_m: Vec3 = Field(..., description="Full extents (x, y, z) in metres.")
    mass_kg: float | Range = Field(...)

    def footprint_radius_m(self) -> float:
        return 0.5 * (self.size_m[0] ** 2 + self.size_m[1] ** 2) ** 0.5


class UrdfObject(ObjectBase):
    """An object from a URDF file (pybullet_data path or relative to the scene file)."""

    shape: Literal["urdf"]
    urdf: str
    scale: float = Field(1.0, gt=0)
    footprint_m: float = Field(..., gt=0, description="Radius of the object's footprint (m), for placement.")
    z_offset_m: float = Field(0.0, description="Height of the URDF origin above the table (m).")
    mass_kg: float | Range | None = Field(None, description="Override the URDF mass (kg).")
    fixed: bool = Field(False, description="Fixed to the world (a tray, a shelf).")

    def footprint_radius_m(self) -> float:
        return self.footprint_m


SceneObject = Annotated[Union[CylinderObject, BoxObject, UrdfObject], Field(discriminator="shape")]


class RobotSpec(Spec):
    base_position_m: Vec3 = (0.0, 0.0, 0.625)
    base_yaw_rad: float = 0.0
    finger_friction: float = Field(1.0, gt=0)


class TableSpec(Spec):
    urdf: str = "table/table.urdf"
    position_m: Vec3 = (0.5, 0.0, 0.0)
    top_height_m: float = Field(0.625, gt=0, description="Height of the table top surface (m).")


class PhysicsSpec(Spec):
    time_step_s: float = Field(1.0 / 240.0, gt=0, le=0.01)
    solver_iterations: int = Field(50, ge=20, le=500)
    gravity_mps2: float = Field(9.81, gt=0)


class SceneSpec(Spec):
    scene: str = Field(..., description="Scene name.")
    description: str = ""
    physics: PhysicsSpec = PhysicsSpec()
    robot: RobotSpec = RobotSpec()
    table: TableSpec = TableSpec()
    objects: tuple[SceneObject, ...] = ()
    min_separation_m: float = Field(0.03, ge=0, description="Free gap between placed objects (m).")
    humans: tuple[HumanSpec, ...] = Field((), description="People in the scene (see bt_manip.plant.human).")

    @model_validator(mode="after")
    def _unique_names(self) -> "SceneSpec":
        seen = set()
        for o in self.objects:
            if o.name in seen:
                raise ValueError(f"two objects are named '{o.name}'")
            seen.add(o.name)
        return self

    def object(self, name: str):
        for o in self.objects:
            if o.name == name:
                return o
        return None


class LoadedScene:
    """A validated scene with its source, for resolving relative paths and messages."""

    def __init__(self, spec: SceneSpec, path: Path, doc: Doc):
        self.spec = spec
        self.path = path
        self.doc = doc

    def resolve(self, rel: str) -> str:
        """A URDF path: relative to the scene file if it exists there, else a pybullet_data path."""
        cand = (self.path.parent / rel).resolve()
        return str(cand) if cand.exists() else rel


def load_scene(path: str | Path, display: str | None = None) -> LoadedScene:
    path = Path(path)
    doc = load(path, display=display)
    if not isinstance(doc.data, dict):
        raise doc.error((), "a scene file must be a mapping with keys such as 'scene' and 'objects'")
    spec = validate(SceneSpec, doc.data, doc)
    return LoadedScene(spec, path, doc)


__all__ = ["SceneSpec", "LoadedScene", "load_scene", "TaskError"]
