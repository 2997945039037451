"""The field tables of ``docs/scenes.md``, generated from the scene models so that they are exact.

``docs/scenes.md`` holds the tables between marker lines ``<!-- fields: NAME -->`` and
``<!-- end fields -->``; :func:`render` replaces what is between them with the tables made now.
``python -m bt_manip.scene_docs`` rewrites the file; a test fails when the file differs from what
:func:`render` makes of it.

Ranges come from the pydantic field constraints; a few are checked by the models' validators
instead (they accept a number or a ``[low, high]`` range), and :data:`VALIDATOR_RANGES` states
those (a test checks that each is enforced at its bounds).
"""

from __future__ import annotations

import re
import sys
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from .catalog import _type_name, unit_of, value_range
from .plant import scene as sc
from .plant.human import HumanSpec, PathStep
from .plant.obstacles import ObstacleSpec

#: Table name -> (model, fields to show: None for all, else the names).
_OBJECT_COMMON = tuple(sc.ObjectBase.model_fields)
SECTIONS: dict[str, tuple[type, tuple[str, ...] | None]] = {
    "scene": (sc.SceneSpec, None),
    "physics": (sc.PhysicsSpec, None),
    "robot": (sc.RobotSpec, None),
    "table": (sc.TableSpec, None),
    "camera": (sc.CameraSpec, None),
    "intrinsics": (sc.Intrinsics, None),
    "object": (sc.ObjectBase, None),
    "region": (sc.Region, None),
    "cylinder": (sc.CylinderObject, tuple(f for f in sc.CylinderObject.model_fields if f not in _OBJECT_COMMON)),
    "box": (sc.BoxObject, tuple(f for f in sc.BoxObject.model_fields if f not in _OBJECT_COMMON)),
    "sphere": (sc.SphereObject, tuple(f for f in sc.SphereObject.model_fields if f not in _OBJECT_COMMON)),
    "urdf": (sc.UrdfObject, tuple(f for f in sc.UrdfObject.model_fields if f not in _OBJECT_COMMON)),
    "mesh": (sc.MeshObject, tuple(f for f in sc.MeshObject.model_fields if f not in _OBJECT_COMMON)),
    "handover_partner": (sc.HandoverPartnerSpec, None),
    "human": (HumanSpec, None),
    "path_step": (PathStep, None),
    "obstacle": (ObstacleSpec, None),
    "operator": (sc.OperatorSpec, None),
}

#: Ranges that the models' validators check rather than the field constraints, by (model, field).
#: "a range: low <= high" means a ``[low, high]`` value must be ordered; its two ends must each
#: be in the stated interval.
VALIDATOR_RANGES: dict[tuple[str, str], str] = {
    ("ObjectBase", "friction"): "(0, 5]; a range: low <= high",
    ("ObjectBase", "yaw_rad"): "[-6.2832, 6.2832]; a range: low <= high",
    ("Region", "x_m"): "each in [-10, 10], low <= high; with the footprint, on the table top",
    ("Region", "y_m"): "each in [-10, 10], low <= high; with the footprint, on the table top",
    ("CylinderObject", "mass_kg"): "(0, 20]; a range: low <= high",
    ("BoxObject", "mass_kg"): "(0, 20]; a range: low <= high",
    ("BoxObject", "size_m"): "each in (0.005, 0.6]",
    ("UrdfObject", "mass_kg"): "(0, 20]; a range: low <= high",
    ("HandoverPartnerSpec", "delay_s"): "[0, 30]; a range: low <= high",
    ("OperatorSpec", "acknowledge_estop_at_s"): "each in [0, 36000]",
    ("HandoverPartnerSpec", "pull_force_n"): "(0, 100]; a range: low <= high",
    ("HandoverPartnerSpec", "ramp_s"): "(0, 10]; a range: low <= high",
    ("HandoverPartnerSpec", "pull_direction"): "each in [-100, 100], not (0, 0, 0); normalised",
    ("HandoverPartnerSpec", "rest_position_m"): "each in [-10, 10]; z >= table top_height_m",
    ("PathStep", "wait_s"): "[0, 3600]; a range: 0 <= low <= high <= 3600",
    ("PathStep", "hold_s"): "[0, 3600]; a range: 0 <= low <= high <= 3600",
    ("ObstacleSpec", "size_m"): "each in (0, 5]",
    ("ObjectBase", "name"): "a name (letters, digits, _; not first a digit), unique in the scene",
    ("ObjectBase", "region"): "exactly one of region, position_m",
    ("ObjectBase", "position_m"): "each in [-10, 10]; exactly one of region, position_m; with the footprint, on the table top",
    ("CameraSpec", "far_m"): "(0.1, 50], above near_m",
    ("CameraSpec", "vertical_fov_deg"): "(5, 150); not with intrinsics",
    ("CameraSpec", "target_m"): "each in [-10, 10]; not position_m",
    ("CameraSpec", "up"): "each in [-100, 100]; not parallel to target_m - position_m",
    ("TableSpec", "urdf"): "an existing file with a <robot> XML root, in the project or pybullet_data",
    ("UrdfObject", "urdf"): "an existing file with a <robot> XML root, in the project or pybullet_data",
}

#: Units of field-name suffixes that the skills catalog does not list.
_MORE_UNITS = {"_px": "px", "_deg": "deg", "_nps": "N/s"}


def _unit(fname: str) -> str:
    for suffix, unit in _MORE_UNITS.items():
        if fname.endswith(suffix):
            return unit
    return unit_of(fname) or ""


def _pattern(info) -> str:
    for m in info.metadata:
        if getattr(m, "pattern", None):
            return "a name (letters, digits, _; not first a digit)"
    return ""

def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "none"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"' if v == "" else v
    if isinstance(v, BaseModel):
        return "see below"
    return str(v)


def _type(ann: Any) -> str:
    text = _type_name(ann)
    text = text.replace("CylinderObject | BoxObject | SphereObject | UrdfObject | MeshObject", "object")
    return text.replace("|", "\\|")


def _default(info) -> str:
    if info.is_required():
        return "required"
    if info.default_factory is not None:
        return _fmt(info.default_factory())
    return _fmt(info.default if info.default is not PydanticUndefined else None)


def table(name: str) -> str:
    """The markdown table of one section of :data:`SECTIONS`."""
    model, fields = SECTIONS[name]
    rows = ["| field | type | unit | default | range | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    for fname in fields if fields is not None else tuple(model.model_fields):
        info = model.model_fields[fname]
        owner = next(c.__name__ for c in model.__mro__ if fname in getattr(c, "__annotations__", {}))
        rng = VALIDATOR_RANGES.get((owner, fname)) or value_range(info) or _pattern(info)
        desc = (info.description or "").replace("|", "\\|").replace("\n", " ")
        rows.append(f"| `{fname}` | {_type(info.annotation)} | {_unit(fname)} | {_default(info)} "
                    f"| {rng} | {desc} |")
    return "\n".join(rows)


def categories() -> str:
    """The table of object categories, the shape model perception fits to each, and the shapes
    whose default category it is."""
    shapes = {"cylinder": sc.CylinderObject, "box": sc.BoxObject, "sphere": sc.SphereObject,
              "urdf": sc.UrdfObject, "mesh": sc.MeshObject}
    rows = ["| category | shape model perception fits | default category of |", "| --- | --- | --- |"]
    for cat in typing.get_args(sc.Category):
        of = ", ".join(f"`shape: {s}`" for s, cls in shapes.items() if cls.default_category == cat)
        rows.append(f"| `{cat}` | {sc.CATEGORY_MODELS[cat]} | {of} |")
    return "\n".join(rows)


_BLOCK = re.compile(r"(<!-- fields: (\w+) -->\n)(.*?)(<!-- end fields -->)", re.S)


def render(text: str) -> str:
    """``text`` with every generated block replaced by the tables made from the models now."""
    def sub(m: re.Match) -> str:
        name = m.group(2)
        body = categories() if name == "categories" else table(name)
        return f"{m.group(1)}{body}\n{m.group(4)}"

    return _BLOCK.sub(sub, text)


def blocks(text: str) -> list[str]:
    """The names of the generated blocks in ``text``, in order."""
    return [m.group(2) for m in _BLOCK.finditer(text)]


DOC = Path(__file__).resolve().parent.parent / "docs" / "scenes.md"


def main(argv: list[str] | None = None) -> int:
    path = Path(argv[0]) if argv else DOC
    text = path.read_text()
    new = render(text)
    if new != text:
        path.write_text(new)
        print(f"updated {path}")
    else:
        print(f"{path} is up to date")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
