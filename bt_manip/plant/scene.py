"""Scene files (``sim/*.yaml``): what the plant is built from, validated as strictly as tasks.

A scene names the robot base, the table, the objects, the camera and (optionally) a handover
partner. Each object is placed per episode inside a region the scene declares, with the episode's
seeded generator. Values that may be randomised (yaw, mass, friction, the partner's pull) accept
either a number or a ``[low, high]`` range.

Every mistake is reported as ``file:line:col: path: message`` before anything runs: the pydantic
models check types and ranges (every number finite, coordinates within 10 m of the origin, colours
0-1, sizes above zero; docs/scenes.md lists the ranges), :func:`check_scene` checks what needs the
whole scene (regions on the table, URDF files that exist, parse as a URDF and lie in the project or
in pybullet_data, objects that fit their regions). A scene holds at most :data:`MAX_OBJECTS`
objects, :data:`MAX_HUMANS` people and :data:`MAX_OBSTACLES` obstacles.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, ClassVar, Literal, Union

from pydantic import Field, field_validator, model_validator

from ..errors import Diagnostic, TaskError
from ..safety.operator import OperatorSpec
from ..spec.base import DirComponent, Rgba, SceneM, Spec
from ..spec.validate import validate
from ..yamlpos import Doc, load
from .human import HumanSpec
from .obstacles import ObstacleSpec

Range = tuple[float, float]
Vec3 = tuple[float, float, float]
#: A point of the world (m), each coordinate within 10 m of the origin.
PointM = tuple[SceneM, SceneM, SceneM]
RangeM = tuple[SceneM, SceneM]
Direction = tuple[DirComponent, DirComponent, DirComponent]
#: Largest yaw accepted (rad): one turn either way (beyond, the value is almost surely in degrees).
MAX_YAW_RAD = 6.2832

#: Most objects one scene may hold: each is a body pybullet steps and a label the camera reports;
#: a table holds a few dozen at most.
MAX_OBJECTS = 200
#: Most people one scene may hold.
MAX_HUMANS = 20
#: Most obstacles one scene may hold.
MAX_OBSTACLES = 200
#: Largest URDF file read to check it (bytes).
MAX_URDF_BYTES = 20_000_000

#: Object categories the camera's instance segmentation reports, and the shape model perception
#: fits to each. ``container`` objects (a tray) are place targets, not things to pick.
CATEGORY_MODELS: dict[str, str] = {
    "cup": "cylinder",
    "bottle": "cylinder",
    "can": "cylinder",
    "cylinder": "cylinder",
    "box": "box",
    "mug": "mug",
    "tray": "container",
    "ball": "sphere",
    "sphere": "sphere",
    "object": "points",
}
#: ``points``: no shape model; perception estimates the object from its point cloud (see
#: ``bt_manip.perception.cloud``). Any other category a scene names is estimated the same way.
Category = Literal["cup", "bottle", "can", "cylinder", "box", "mug", "tray", "ball", "sphere", "object"]
#: A category of the user's own (no shape model: estimated from the points).
UserCategory = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]*$")]
#: Labels the segmentation gives to what is not an object.
RESERVED_CATEGORIES = ("table", "robot", "person")


def _check_range(r: Range | None) -> None:
    if r is not None and r[0] > r[1]:
        raise ValueError(f"low {r[0]} is above high {r[1]}")


def _check_value(v: float | Range, low: float, high: float, closed: bool = False) -> None:
    vals = v if isinstance(v, tuple) else (v,)
    if isinstance(v, tuple):
        _check_range(v)
    for x in vals:
        if not math.isfinite(x):
            raise ValueError(f"must be a finite number (got {x})")
        if not ((low <= x) if closed else (low < x)) or not x <= high:
            raise ValueError(f"must be in {'[' if closed else '('}{low}, {high}] (got {x})")


def _in(low: float, high: float, closed: bool = False):
    """A field validator: a number or a [low, high] range, each value in (low, high] ([low, high]
    when ``closed``). As a field validator (not a model one) its error points at the field's own
    line:col, and the other fields of the same object are still checked."""
    def check(cls, v):
        if v is not None:
            _check_value(v, low, high, closed)
        return v
    return classmethod(check)


def _ordered(cls, v):
    """A field validator: a [low, high] range with low <= high."""
    if isinstance(v, tuple):
        _check_range(v)
    return v


class Region(Spec):
    """An axis-aligned rectangle on the table, in world metres."""

    x_m: RangeM = Field(..., description="[low, high] x range (m).")
    y_m: RangeM = Field(..., description="[low, high] y range (m).")

    _x_y_ordered = field_validator("x_m", "y_m")(classmethod(_ordered))


class ObjectBase(Spec):
    name: str = Field(..., pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="Object name used by tasks.")
    category: Category | UserCategory | None = Field(
        None, description="What the camera's segmentation calls it (cup, bottle, box, mug, tray, ball, ...); "
        "it picks the shape model perception fits (any other name: none, the estimate is the point cloud). "
        "Default: from the shape.")
    region: Region | None = Field(None, description="Placement region; the seed picks a point inside.")
    position_m: tuple[SceneM, SceneM] | None = Field(None, description="Fixed (x, y) on the table (m).")
    yaw_rad: float | Range = Field(0.0, description="Yaw (rad), or a [low, high] range.")
    friction: float | Range = Field(1.0, description="Lateral friction coefficient, or a [low, high] range.")
    color_rgba: Rgba = Field((0.85, 0.35, 0.2, 1.0), description="Colour (red, green, blue, alpha), each 0-1; "
                             "ignored by URDF objects, which keep their own.")
    perceived: bool = Field(True, description="false: the camera's segmentation does not report it (an "
                            "unmodelled obstacle that perception and planning know nothing about).")

    @model_validator(mode="after")
    def _placement(self) -> "ObjectBase":
        if (self.region is None) == (self.position_m is None):
            raise ValueError(f"object '{self.name}': give exactly one of 'region' or 'position_m'")
        return self

    _yaw = field_validator("yaw_rad")(_in(-MAX_YAW_RAD, MAX_YAW_RAD, closed=True))
    _friction = field_validator("friction")(_in(0.0, 5.0))

    @field_validator("category")
    @classmethod
    def _not_reserved(cls, v):
        if v in RESERVED_CATEGORIES:
            raise ValueError(f"'{v}' is what the camera calls the {v}, not an object category")
        return v

    def footprint_radius_m(self) -> float:  # pragma: no cover - every shape overrides it
        raise NotImplementedError

    @property
    def kind(self) -> str:
        """The category, defaulted from the shape."""
        return self.category or self.default_category

    default_category: ClassVar[str] = "object"


class CylinderObject(ObjectBase):
    """A cylinder: upright (a cup, a can, a bottle) or lying on its side (its axis along the yaw)."""

    shape: Literal["cylinder"] = Field(..., description="Selects this object type.")
    radius_m: float = Field(..., gt=0.005, le=0.3, description="Radius of the cylinder (m).")
    height_m: float = Field(..., gt=0.005, le=0.6, description="Height (length) of the cylinder (m).")
    mass_kg: float | Range = Field(..., description="Mass (kg), or a [low, high] range.")
    orientation: Literal["upright", "lying"] = Field(
        "upright", description="upright: stands on an end face; lying: on its side, the axis horizontal "
        "along yaw_rad.")
    default_category: ClassVar[str] = "cylinder"

    _mass = field_validator("mass_kg")(_in(0.0, 20.0))

    def footprint_radius_m(self) -> float:
        if self.orientation == "lying":
            return 0.5 * math.hypot(self.height_m, 2 * self.radius_m)
        return self.radius_m

    @property
    def kind(self) -> str:
        # A lying cylinder is not what the upright-cylinder model describes.
        if self.category is None and self.orientation == "lying":
            return "object"
        return self.category or self.default_category


class SphereObject(ObjectBase):
    """A ball resting on the table."""

    shape: Literal["sphere"] = Field(..., description="Selects this object type.")
    radius_m: float = Field(..., gt=0.005, le=0.3, description="Radius of the ball (m).")
    mass_kg: float | Range = Field(..., description="Mass (kg), or a [low, high] range.")
    rolling_friction: float = Field(0.001, ge=0.0, le=0.1, description="Rolling friction (m): keeps a "
                                    "ball from rolling away on a flat table.")
    default_category: ClassVar[str] = "ball"

    _mass = field_validator("mass_kg")(_in(0.0, 20.0))

    def footprint_radius_m(self) -> float:
        return self.radius_m


class BoxObject(ObjectBase):
    """A box resting on its largest face."""

    shape: Literal["box"] = Field(..., description="Selects this object type.")
    size_m: Vec3 = Field(..., description="Full extents (x, y, z) in metres.")
    mass_kg: float | Range = Field(..., description="Mass (kg), or a [low, high] range.")
    default_category: ClassVar[str] = "box"

    @field_validator("size_m")
    @classmethod
    def _size(cls, v: Vec3) -> Vec3:
        if any(not (0.005 < s <= 0.6) for s in v):
            raise ValueError(f"every extent must be in (0.005, 0.6] m (got {list(v)})")
        return v

    _mass = field_validator("mass_kg")(_in(0.0, 20.0))

    def footprint_radius_m(self) -> float:
        return 0.5 * (self.size_m[0] ** 2 + self.size_m[1] ** 2) ** 0.5


class UrdfObject(ObjectBase):
    """An object from a URDF file (pybullet_data path or relative to the scene file).

    ``urdf`` may be a glob (``random_urdfs/*/*.urdf``): each episode draws one of the matching
    files with its seed; with ``fit_width_m`` each is scaled to fit the gripper.

    With ``roll_rad`` or ``pitch_rad`` it is turned about the world x then y axis before the
    yaw; it is dropped from where it is put and settles on the table (an object that would start
    inside the table is first lifted clear of it).
    """

    shape: Literal["urdf"] = Field(..., description="Selects this object type.")
    urdf: str = Field(..., description="URDF file: relative to the scene file, else a pybullet_data path.")
    scale: float = Field(1.0, gt=0, le=10.0, description="Scale factor applied to the whole URDF.")
    footprint_m: float = Field(..., gt=0, le=1.0, description="Radius of the object's footprint (m), for placement.")
    z_offset_m: float = Field(0.0, ge=-0.5, le=0.5, description="Height of the URDF origin above the table (m).")
    roll_rad: float | Range = Field(0.0, description="Roll about the world x axis (rad), or a [low, high] range.")
    pitch_rad: float | Range = Field(0.0, description="Pitch about the world y axis (rad), or a [low, high] range.")
    mass_kg: float | Range | None = Field(None, description="Override the URDF mass (kg).")
    fixed: bool = Field(False, description="Fixed to the world (a tray, a shelf).")
    fit_width_m: float | None = Field(None, gt=0.005, le=0.5, description="Scale the object down (after "
                                      "scale) until the narrower side of its footprint's box is at most this (m).")

    _mass = field_validator("mass_kg")(_in(0.0, 20.0))
    _rp_ordered = field_validator("roll_rad", "pitch_rad")(classmethod(_ordered))

    def footprint_radius_m(self) -> float:
        return self.footprint_m


class MeshObject(ObjectBase):
    """A rigid object from a triangle mesh (.obj or .stl), convex-decomposed by pybullet's loader
    only as far as the file's own parts go (each part's convex hull collides).

    Placed with its lowest point on the table, turned by ``roll_rad``, ``pitch_rad`` and the yaw.
    ``mesh`` may be a glob (one file drawn per episode), ``fit_width_m`` scales each to fit.
    """

    shape: Literal["mesh"] = Field(..., description="Selects this object type.")
    mesh: str = Field(..., pattern=r"(?i)\.(obj|stl)$", description="Mesh file (.obj or .stl): relative to "
                      "the scene file, else a pybullet_data path.")
    scale: float | Vec3 = Field(1.0, description="Scale of the mesh's units to metres: one factor or (x, y, z).")
    footprint_m: float = Field(..., gt=0, le=1.0, description="Radius of the object's footprint (m), for placement.")
    mass_kg: float | Range = Field(..., description="Mass (kg), or a [low, high] range.")
    roll_rad: float | Range = Field(0.0, description="Roll about the world x axis (rad), or a [low, high] range.")
    pitch_rad: float | Range = Field(0.0, description="Pitch about the world y axis (rad), or a [low, high] range.")
    fit_width_m: float | None = Field(None, gt=0.005, le=0.5, description="Scale the object down (after "
                                      "scale) until the narrower side of its footprint's box is at most this (m).")

    _mass = field_validator("mass_kg")(_in(0.0, 20.0))
    _rp_ordered = field_validator("roll_rad", "pitch_rad")(classmethod(_ordered))

    @field_validator("scale")
    @classmethod
    def _scale(cls, v):
        for s in (v if isinstance(v, tuple) else (v,)):
            if not (0 < s <= 100.0):
                raise ValueError(f"every scale factor must be in (0, 100] (got {s})")
        return v

    def footprint_radius_m(self) -> float:
        return self.footprint_m


SceneObject = Annotated[Union[CylinderObject, BoxObject, SphereObject, UrdfObject, MeshObject],  # noqa: UP007
                        Field(discriminator="shape")]


class RobotSpec(Spec):
    base_position_m: PointM = Field((0.0, 0.0, 0.625), description="Position of the Panda's base in the world (m).")
    base_yaw_rad: float = Field(0.0, ge=-MAX_YAW_RAD, le=MAX_YAW_RAD,
                                description="Yaw of the Panda's base about the world z axis (rad).")
    finger_friction: float = Field(1.0, gt=0, le=5.0, description="Lateral friction coefficient of the finger pads.")
    wrist_force_noise_n: float = Field(
        0.0, ge=0, le=10.0, description="Standard deviation of white noise on each wrist force axis (N).")


class TableSpec(Spec):
    urdf: str = Field("table/table.urdf", description="Table URDF: relative to the scene file, else a pybullet_data path.")
    position_m: PointM = Field((0.5, 0.0, 0.0), description="Position of the table URDF's origin (m); the top is centred above it.")
    top_height_m: float = Field(0.625, gt=0, le=2.0, description="Height of the table top surface (m).")
    size_m: tuple[Annotated[float, Field(gt=0, le=5.0)], Annotated[float, Field(gt=0, le=5.0)]] = Field(
        (1.5, 1.0), description="Extent (x, y) of the table top (m), each in (0, 5].")


class PhysicsSpec(Spec):
    time_step_s: float = Field(1.0 / 240.0, ge=1e-4, le=0.01, description="Physics step (s), in [0.0001, 0.01]; "
                               "the safety monitor runs at every step.")
    solver_iterations: int = Field(50, ge=20, le=500, description="Iterations of pybullet's constraint solver per step.")
    gravity_mps2: float = Field(9.81, gt=0, le=30.0, description="Gravity, pointing down the world z axis (m/s^2).")


class Intrinsics(Spec):
    """Pinhole intrinsics in pixels (OpenCV convention: x right, y down, principal point)."""

    fx_px: float = Field(..., gt=1, le=100_000, description="Focal length along x (px).")
    fy_px: float = Field(..., gt=1, le=100_000, description="Focal length along y (px).")
    cx_px: float = Field(..., ge=0, le=1280, description="Principal point x (px).")
    cy_px: float = Field(..., ge=0, le=960, description="Principal point y (px).")


class CameraSpec(Spec):
    """A fixed RGB-D camera looking at the table (rendered headless on demand)."""

    position_m: PointM = Field((0.95, 0.0, 1.45), description="Camera centre in the world (m).")
    target_m: PointM = Field((0.45, 0.0, 0.63), description="Point the optical axis passes through (m).")
    up: Direction = Field((0.0, 0.0, 1.0), description="World direction that is 'up' in the image.")
    width_px: int = Field(320, ge=32, le=1280, description="Image width (px).")
    height_px: int = Field(240, ge=32, le=960, description="Image height (px).")
    vertical_fov_deg: float | None = Field(None, gt=5, lt=150, description="Vertical field of view (deg); "
                                           "default 45 when no intrinsics are given.")
    intrinsics: Intrinsics | None = Field(None, description="Pinhole intrinsics instead of a field of view.")
    near_m: float = Field(0.05, gt=0, le=1.0, description="Near clipping distance (m).")
    far_m: float = Field(4.0, gt=0.1, le=50.0, description="Far clipping distance (m); must be above near_m.")
    depth_noise_std_m: float = Field(0.001, ge=0, le=0.05, description="Depth noise std at 1 m range (m); "
                                     "it grows with the square of the range.")

    @model_validator(mode="after")
    def _consistent(self) -> "CameraSpec":
        if self.vertical_fov_deg is not None and self.intrinsics is not None:
            raise ValueError("give either 'vertical_fov_deg' or 'intrinsics', not both")
        if self.far_m <= self.near_m:
            raise ValueError(f"far_m {self.far_m} must be above near_m {self.near_m}")
        d = [t - p for t, p in zip(self.target_m, self.position_m)]
        if sum(c * c for c in d) < 1e-6:
            raise ValueError("target_m must differ from position_m")
        cross = (d[1] * self.up[2] - d[2] * self.up[1], d[2] * self.up[0] - d[0] * self.up[2],
                 d[0] * self.up[1] - d[1] * self.up[0])
        if sum(c * c for c in cross) < 1e-9:
            raise ValueError("up must not be parallel to the viewing direction")
        return self

    def intrinsics_px(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) in pixels."""
        if self.intrinsics is not None:
            i = self.intrinsics
            return i.fx_px, i.fy_px, i.cx_px, i.cy_px
        fov = math.radians(self.vertical_fov_deg if self.vertical_fov_deg is not None else 45.0)
        f = 0.5 * self.height_px / math.tan(fov / 2)
        return f, f, self.width_px / 2, self.height_px / 2


class HandoverPartnerSpec(Spec):
    """A person's hand (a kinematic body) that takes an object from the robot.

    The hand waits at ``rest_position_m``; once the robot holds an object still inside
    ``reach_radius_m`` it reaches to ``hand_gap_m`` from the object along ``pull_direction``
    (it never touches the object), waits ``delay_s``, then pulls the object with a force that
    ramps to ``pull_force_n`` over ``ramp_s``. When the robot lets go, the hand closes on the object
    and carries it back. ``behaviour: push`` pushes towards the robot instead, ``idle`` never pulls.
    """

    rest_position_m: PointM = Field(..., description="Where the hand waits (m).")
    pull_direction: Direction = Field(..., description="Direction the person pulls in (world, towards the person).")
    reach_radius_m: float = Field(0.35, gt=0, le=2.0, description="Object distance from the rest position "
                                  "at which the hand starts to reach (m).")
    reach_speed_mps: float = Field(0.3, gt=0, le=2.0, description="Speed of the hand as it reaches and returns (m/s).")
    hand_gap_m: float = Field(0.04, ge=0.02, le=0.2, description="Gap kept between hand and object (m).")
    delay_s: float | Range = Field((0.3, 1.5), description="Wait after reaching before pulling (s).")
    pull_force_n: float | Range = Field((8.0, 20.0), description="Peak pull force (N).")
    ramp_s: float | Range = Field((0.1, 0.6), description="Time to ramp up to the peak force (s).")
    behaviour: Literal["take", "push", "idle"] = Field("take", description="take (pull), push, or idle.")
    size_m: tuple[Annotated[float, Field(gt=0, le=0.5)], Annotated[float, Field(gt=0, le=0.5)],
                  Annotated[float, Field(gt=0, le=0.5)]] = Field(
        (0.09, 0.05, 0.025), description="Extent of the hand box (m), each in (0, 0.5].")

    @field_validator("pull_direction")
    @classmethod
    def _nonzero(cls, v: Vec3) -> Vec3:
        if sum(c * c for c in v) < 1e-9:
            raise ValueError("must not be the zero vector")
        return v

    _delay = field_validator("delay_s")(_in(-1e-9, 30.0))
    _pull = field_validator("pull_force_n")(_in(0.0, 100.0))
    _ramp = field_validator("ramp_s")(_in(0.0, 10.0))


class SceneSpec(Spec):
    scene: str = Field(..., description="Scene name.")
    description: str = Field("", description="One line for people: what the scene is for.")
    physics: PhysicsSpec = Field(PhysicsSpec(), description="Simulation step, solver and gravity.")
    robot: RobotSpec = Field(RobotSpec(), description="Where the Panda stands, finger friction, wrist sensor noise.")
    table: TableSpec = Field(TableSpec(), description="The table the objects stand on.")
    camera: CameraSpec = Field(CameraSpec(), description="The fixed RGB-D camera perception uses.")
    objects: tuple[SceneObject, ...] = Field((), max_length=MAX_OBJECTS,
                                             description=f"Things on the table; tasks name them (at most {MAX_OBJECTS}).")
    handover_partner: HandoverPartnerSpec | None = Field(None, description="A hand that takes an object "
                                                         "from the robot (for handover).")
    min_separation_m: float = Field(0.03, ge=0, le=0.5, description="Free gap between placed objects (m).")
    humans: tuple[HumanSpec, ...] = Field((), max_length=MAX_HUMANS, description="People in the scene (see "
                                          f"bt_manip.plant.human; at most {MAX_HUMANS}).")
    obstacles: tuple[ObstacleSpec, ...] = Field((), max_length=MAX_OBSTACLES, description="Unmodelled fixed boxes: "
                                                "no object, no camera label (see bt_manip.plant.obstacles; "
                                                f"at most {MAX_OBSTACLES}).")
    operator: OperatorSpec | None = Field(None, description="A scripted operator who resets latched emergency "
                                          "stops (see bt_manip.safety.operator); none: nobody does.")

    @field_validator("objects")
    @classmethod
    def _unique_names(cls, objects):
        # A field validator: the error is at the objects list, not at the top of the file.
        seen: dict[str, int] = {}
        for i, o in enumerate(objects):
            if o.name in seen:
                raise ValueError(f"two objects are named '{o.name}' (objects[{seen[o.name]}] and objects[{i}])")
            seen[o.name] = i
        return objects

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

    def resolve_glob(self, pattern: str) -> list[str]:
        """The files a glob matches, next to the scene file, else in pybullet_data (sorted)."""
        return _glob(self.path, pattern)

    def resolve(self, rel: str) -> str:
        """A URDF or mesh path: relative to the scene file if it exists there, else a pybullet_data path."""
        cand = (self.path.parent / rel).resolve()
        return str(cand) if cand.exists() else rel


def _pybullet_data() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath()).resolve()


def urdf_problem(scene_path: Path, rel: str, kind: str = "urdf") -> str | None:
    """Why the URDF (``kind`` 'urdf') or mesh ('mesh') file ``rel`` of the scene at ``scene_path``
    cannot be used, or None.

    The file is looked for next to the scene, then in pybullet_data; it must be a readable file of
    at most :data:`MAX_URDF_BYTES` (a URDF: whose XML root is ``<robot>``; a mesh: .obj or .stl),
    inside the scene's project (see :mod:`bt_manip.spec.paths`) or pybullet_data. A glob must match
    at least one file, and every file it matches is checked the same way."""
    from ..spec.paths import allowed_roots, escape_problem, inside

    label = "URDF file" if kind == "urdf" else "mesh file"
    if not rel.strip():
        return f"the {label.split()[0]} path is empty"
    if is_glob(rel):
        hits = [Path(h) for h in _glob(scene_path, rel)]
        if not hits:
            return (f"{label} not found: {rel} (looked next to the scene and in pybullet_data); "
                    "no file matches the glob")
    else:
        near = scene_path.parent / rel
        data = _pybullet_data() / rel
        target = near if near.exists() else data if data.exists() else None
        if target is None:
            return f"{label} not found: {rel} (looked next to the scene and in pybullet_data)"
        hits = [target]
    for target in hits:
        if not inside(target, allowed_roots(scene_path) + [_pybullet_data()]):
            return escape_problem(target, scene_path, label)
        bad = file_problem(target, kind, rel if len(hits) == 1 else f"{rel} ({target.name})")
        if bad:
            return bad
    return None


def file_problem(target: Path, kind: str, shown: str) -> str | None:
    """Why ``target`` is not a usable file of ``kind`` ('urdf': XML with a ``<robot>`` root;
    'mesh': a non-empty .obj or .stl), or None."""
    if target.is_dir():
        return f"{shown} is a directory, not a file"
    try:
        size = target.stat().st_size
        if size > MAX_URDF_BYTES:
            return f"{shown} is {size} bytes; at most {MAX_URDF_BYTES} are read"
        raw = target.read_bytes()
    except OSError as exc:
        return f"cannot read {shown}: {exc.strerror or exc}"
    if kind == "mesh":
        if target.suffix.lower() not in (".obj", ".stl"):
            return f"{shown} is not a mesh file: a mesh is an .obj or .stl file"
        return f"{shown} is empty" if not raw.strip() else None
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        return f"{shown} is not a URDF file: it does not parse as XML ({exc})"
    if root.tag != "robot":
        return f"{shown} is not a URDF file: its XML root is <{root.tag}>, not <robot>"
    return None


def is_glob(rel: str) -> bool:
    return any(ch in rel for ch in "*?[")


def _glob(scene_path: Path, pattern: str) -> list[str]:
    import pybullet_data

    for root in (scene_path.parent, Path(pybullet_data.getDataPath())):
        hits = sorted(str(f) for f in root.glob(pattern) if f.is_file())
        if hits:
            return hits
    return []


def _footprint(o) -> tuple:
    """An object's outline on the table at its fixed position: ('circle', x, y, r) or, for a box of
    fixed yaw, ('rect', x, y, half_x, half_y, yaw)."""
    x, y = o.position_m
    if isinstance(o, BoxObject) and not isinstance(o.yaw_rad, tuple):
        return ("rect", x, y, o.size_m[0] / 2, o.size_m[1] / 2, float(o.yaw_rad))
    return ("circle", x, y, o.footprint_radius_m())


def _rect_corners(f) -> list[tuple[float, float]]:
    _, x, y, hx, hy, yaw = f
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x + c * a - s * b, y + s * a + c * b) for a, b in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]


def _overlap_m(f1, f2) -> float:
    """How far two footprints interpenetrate (m); <= 0 when they are apart or touch."""
    if f1[0] == "rect" and f2[0] == "circle":
        f1, f2 = f2, f1
    if f1[0] == "circle" and f2[0] == "circle":
        return f1[3] + f2[3] - math.hypot(f1[1] - f2[1], f1[2] - f2[2])
    if f1[0] == "circle":  # circle against rectangle: the circle's centre in the box's frame
        _, cx, cy, r = f1
        _, x, y, hx, hy, yaw = f2
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * (cx - x) + s * (cy - y), -s * (cx - x) + c * (cy - y)
        du, dv = max(abs(u) - hx, 0.0), max(abs(v) - hy, 0.0)
        if du == 0.0 and dv == 0.0:  # the centre is inside the box
            return r + min(hx - abs(u), hy - abs(v))
        return r - math.hypot(du, dv)
    # Two rectangles: the least overlap over the four separating axes (their edge normals).
    p1, p2 = _rect_corners(f1), _rect_corners(f2)
    least = math.inf
    for yaw in (f1[5], f2[5]):
        for ax in ((math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))):
            a = [ax[0] * px + ax[1] * py for px, py in p1]
            b = [ax[0] * px + ax[1] * py for px, py in p2]
            least = min(least, min(max(a), max(b)) - max(min(a), min(b)))
    return least


def check_scene(spec: SceneSpec, path: Path, doc: Doc) -> list[Diagnostic]:
    """Checks that need the whole scene: every problem, with the position of the value at fault."""
    errs: list[Diagnostic] = []
    t = spec.table
    x0, x1 = t.position_m[0] - t.size_m[0] / 2, t.position_m[0] + t.size_m[0] / 2
    y0, y1 = t.position_m[1] - t.size_m[1] / 2, t.position_m[1] + t.size_m[1] / 2
    bad = urdf_problem(path, t.urdf)
    if bad:
        errs.append(Diagnostic(doc.pos(("table", "urdf")), "table.urdf", bad))
    for i, o in enumerate(spec.objects):
        base = ("objects", i)
        r = o.footprint_radius_m()
        if o.region is not None:
            for axis, (lo, hi), (a, b) in (("x_m", o.region.x_m, (x0, x1)), ("y_m", o.region.y_m, (y0, y1))):
                if lo - r < a - 1e-9 or hi + r > b + 1e-9:
                    errs.append(Diagnostic(
                        doc.pos(base + ("region", axis)), f"objects[{i}].region.{axis}",
                        f"object '{o.name}' (footprint radius {r:.3f} m) placed in [{lo}, {hi}] would "
                        f"overhang the table, whose top spans [{a:.3f}, {b:.3f}]"))
        elif o.position_m is not None:
            x, y = o.position_m
            if not (x0 + r <= x <= x1 - r and y0 + r <= y <= y1 - r):
                errs.append(Diagnostic(doc.pos(base + ("position_m",)), f"objects[{i}].position_m",
                                       f"object '{o.name}' at ({x}, {y}) is not on the table top "
                                       f"x [{x0:.3f}, {x1:.3f}], y [{y0:.3f}, {y1:.3f}]"))
        bad = urdf_problem(path, o.urdf) if isinstance(o, UrdfObject) else None
        if bad:
            errs.append(Diagnostic(doc.pos(base + ("urdf",)), f"objects[{i}].urdf", bad))
        bad = urdf_problem(path, o.mesh, "mesh") if isinstance(o, MeshObject) else None
        if bad:
            errs.append(Diagnostic(doc.pos(base + ("mesh",)), f"objects[{i}].mesh", bad))
    # Objects at fixed positions must not interpenetrate: pybullet would push them apart at the start
    # (the regions' objects are kept clear of them, and of each other, when an episode is built).
    # A container (a tray) may hold objects put in it.
    fixed = [(i, o, _footprint(o)) for i, o in enumerate(spec.objects)
             if o.position_m is not None and CATEGORY_MODELS.get(o.kind) != "container"]
    for k, (i, o, f) in enumerate(fixed):
        for j, q, g in fixed[:k]:
            depth = _overlap_m(g, f)
            if depth > 1e-3:
                errs.append(Diagnostic(doc.pos(("objects", i, "position_m")), f"objects[{i}].position_m",
                                       f"object '{o.name}' at {tuple(o.position_m)} overlaps object "
                                       f"'{q.name}' at {tuple(q.position_m)} by {1000 * depth:.0f} mm "
                                       f"(objects[{j}]); move one of them"))
    if spec.handover_partner is not None:
        hp = spec.handover_partner
        rx, ry, rz = hp.rest_position_m
        if rz < t.top_height_m:
            errs.append(Diagnostic(doc.pos(("handover_partner", "rest_position_m")),
                                   "handover_partner.rest_position_m",
                                   f"the hand rests below the table top (z {rz} < {t.top_height_m})"))
    return errs


def load_scene(path: str | Path, display: str | None = None) -> LoadedScene:
    path = Path(path)
    doc = load(path, display=display, max_items={
        ("objects",): (MAX_OBJECTS, f"a scene holds at most {MAX_OBJECTS} objects"),
        ("humans",): (MAX_HUMANS, f"a scene holds at most {MAX_HUMANS} people"),
        ("obstacles",): (MAX_OBSTACLES, f"a scene holds at most {MAX_OBSTACLES} obstacles"),
    })
    if not isinstance(doc.data, dict):
        raise doc.error((), "a scene file must be a mapping with keys such as 'scene' and 'objects'")
    spec = validate(SceneSpec, doc.data, doc)
    errs = check_scene(spec, path, doc)
    if errs:
        raise TaskError(errs)
    return LoadedScene(spec, path, doc)


__all__ = ["SceneSpec", "LoadedScene", "load_scene", "TaskError", "CATEGORY_MODELS"]
