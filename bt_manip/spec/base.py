"""Base classes of the task language: strict, frozen models with units in their field names.

This module knows nothing about py_trees or pybullet. Node kinds are tied to their behaviours only
through the registry (:mod:`bt_manip.registry`).
"""

from __future__ import annotations

import re
import types
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, Union, get_args, get_origin

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

from ..errors import SourcePos

#: A blackboard key name: letters, digits and ``_``, not starting with a digit. ``/`` is kept for
#: the loader's scoping of keys inside subtree uses (``pick@1/est``), so a task cannot write one.
BB_KEY_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*$"
#: A blackboard reference as written in a task: ``"{grasp}"``.
BB_REF_PATTERN = r"^\{[A-Za-z_][A-Za-z0-9_]*\}$"
_BB_REF = re.compile(BB_REF_PATTERN)


class Spec(BaseModel):
    """Every model of the task language: unknown keys are errors, values are immutable, and every
    number is finite (NaN and infinity are refused, also when a model is built from Python data)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True)


@dataclass(frozen=True)
class BB:
    """Field marker: the field names a blackboard key that the node reads or writes.

    ``types`` are value types by name: for a read, the types the node accepts; for a write, the
    one type it produces. ``"any"`` is not checked. The loader checks at load time that every read
    of a key accepts what the key's writers produce (:data:`VALUE_TYPES` names the known ones).
    """

    access: Literal["read", "write"]
    types: tuple[str, ...] = ("any",)


#: Value types passed between skills on the blackboard: name -> what it is, in words.
VALUE_TYPES: dict[str, str] = {
    "ObjectEstimate": "object estimate",
    "list[ObjectEstimate]": "list of object estimates",
    "list[Grasp]": "ranked list of grasps",
    "Grasp": "grasp",
    "PlaceTarget": "place target",
}


def _bb_markers(metadata: list, annotation: Any) -> Iterator[BB]:
    """The :class:`BB` markers of a field: on the field itself (``BBRead``) or inside an optional
    (``BBWrite | None``), where pydantic keeps the ``Annotated`` metadata in the union's arguments."""
    for meta in metadata:
        if isinstance(meta, BB):
            yield meta
    if get_origin(annotation) in (Union, types.UnionType):
        for arg in get_args(annotation):
            if get_origin(arg) is Annotated:
                for meta in arg.__metadata__:
                    if isinstance(meta, BB):
                        yield meta


#: A world coordinate (m) of a target: within 3 m of the world origin, where the robot stands (a
#: value beyond is almost surely in millimetres).
WorldM = Annotated[float, Field(ge=-3.0, le=3.0)]
#: An angle (rad), within one turn either way (a value beyond is almost surely in degrees).
AngleRad = Annotated[float, Field(ge=-6.2832, le=6.2832)]

#: A coordinate of a scene (m): within 10 m of the world origin (the table, the robot and the
#: people of a scene are within a few metres of it; a value beyond is almost surely in mm).
SceneM = Annotated[float, Field(ge=-10.0, le=10.0)]
#: A colour channel or alpha, 0-1.
Unit = Annotated[float, Field(ge=0.0, le=1.0)]
#: A colour (red, green, blue, alpha), each 0-1.
Rgba = tuple[Unit, Unit, Unit, Unit]
#: A component of a direction vector (its length does not matter, only that it is not zero).
DirComponent = Annotated[float, Field(ge=-100.0, le=100.0)]

#: A field holding ``"{key}"`` that the node reads.
BBRead = Annotated[str, Field(pattern=BB_REF_PATTERN), BB("read")]
#: A field holding ``"{key}"`` that the node writes.
BBWrite = Annotated[str, Field(pattern=BB_REF_PATTERN), BB("write")]


def BBReadOf(*types: str) -> Any:
    """A field holding ``"{key}"`` that the node reads, accepting values of these types only:
    ``grasp: BBReadOf("Grasp", "list[Grasp]")``."""
    return Annotated[str, Field(pattern=BB_REF_PATTERN), BB("read", tuple(types) or ("any",))]


def BBWriteOf(type_: str) -> Any:
    """A field holding ``"{key}"`` that the node writes a value of type ``type_`` to."""
    return Annotated[str, Field(pattern=BB_REF_PATTERN), BB("write", (type_,))]


def bb_key(ref: str) -> str:
    """``"{grasp}"`` -> ``"grasp"``."""
    if not _BB_REF.match(ref):
        raise ValueError(f"not a blackboard reference: {ref!r}")
    return ref[1:-1]


def is_bb_ref(value: Any) -> bool:
    return isinstance(value, str) and bool(_BB_REF.match(value))


_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def unquoted_key(value: Any) -> str | None:
    """The key name of ``{bottle}`` written without quotes, which YAML reads as the mapping
    ``{'bottle': None}``; None for anything else."""
    if isinstance(value, dict) and len(value) == 1:
        (name, inner), = value.items()
        if inner is None and isinstance(name, str) and _IDENT.match(name):
            return name
    return None


def bb_ref_hint(value: Any) -> str | None:
    """How to write a blackboard key, for a value that is not ``"{key}"``; None when the value
    does not look like an attempt at one (a number, a list, ...)."""
    name = unquoted_key(value)
    if name is not None:
        return f'write "{{{name}}}" in quotes: unquoted, YAML reads {{{name}}} as a mapping'
    if isinstance(value, str) and not value.startswith("$"):  # '$p': a parameter, judged as such
        bare = value.strip().strip("{}\"'").strip()
        if _IDENT.match(bare):
            return f'a blackboard key is written in braces and quotes: "{{{bare}}}"'
        return ('a blackboard key is written in braces and quotes, with a name of letters, digits and _: '
                f'"{{grasp}}" (got {value!r})')
    return None


#: Blackboard markers of each node class, by field (a class's fields do not change once it is made;
#: the loader asks for them several times per node).
_BB_CACHE: dict[type, dict[str, BB]] = {}


def _bb_of(cls: type) -> dict[str, BB]:
    got = _BB_CACHE.get(cls)
    if got is None:
        got = {}
        for fname, info in cls.model_fields.items():
            for meta in _bb_markers(info.metadata, info.annotation):
                got[fname] = meta
        _BB_CACHE[cls] = got
    return got


class NodeSpec(Spec):
    """Base of every tree node. ``name`` is shown in tree views and logs."""

    #: Node category, set by subclasses: 'composite' (children), 'decorator' (child), 'leaf'.
    category: ClassVar[str] = "leaf"
    #: Fields that hold child nodes, in tick order; the loader parses them as nodes.
    node_fields: ClassVar[tuple[str, ...]] = ()
    #: False for kinds the loader makes itself (a subtree use); they cannot be written in a task.
    written: ClassVar[bool] = True

    name: str | None = Field(None, description="Display name in tree views and logs.")

    _src: SourcePos | None = PrivateAttr(None)
    _path: str = PrivateAttr("")
    _kind: str = PrivateAttr("")
    #: Field name -> blackboard key after key scoping (set by the loader for subtree bodies).
    _keys: dict = PrivateAttr(default_factory=dict)
    #: Where the loader found the node: (Src, document path of its body, path in the tree).
    _loc: Any = PrivateAttr(None)

    # -- position and identity, set by the loader ------------------------------------------
    @property
    def src(self) -> SourcePos | None:
        return self._src

    @property
    def path(self) -> str:
        return self._path

    @property
    def kind(self) -> str:
        return self._kind

    def placed(self, kind: str, src: SourcePos | None, path: str) -> "NodeSpec":
        self._kind, self._src, self._path = kind, src, path
        return self

    # -- blackboard ------------------------------------------------------------------------
    @classmethod
    def bb_fields(cls) -> dict[str, str]:
        """Field name -> 'read' | 'write' for the blackboard fields of this node kind."""
        return {f: m.access for f, m in _bb_of(cls).items()}

    @classmethod
    def bb_types(cls) -> dict[str, tuple[str, ...]]:
        """Field name -> value types: accepted (a read field) or produced (a write field, one)."""
        return {f: m.types for f, m in _bb_of(cls).items()}

    def bb_reads(self) -> dict[str, str]:
        """Field name -> blackboard key read by this node (unset optional fields skipped).

        Keys are scoped: inside a subtree use, ``"{est}"`` becomes ``"pick@1/est"`` unless the
        value came in through a parameter (then it is the caller's key).
        """
        return self._bb("read")

    def bb_writes(self) -> dict[str, str]:
        """Field name -> blackboard key written by this node (scoped like :meth:`bb_reads`)."""
        return self._bb("write")

    def _bb(self, access: str) -> dict[str, str]:
        out = {}
        for f, a in self.bb_fields().items():
            value = getattr(self, f)
            if a == access and value is not None:
                out[f] = self._keys.get(f) or bb_key(value)
        return out

    def scoped(self, keys: dict[str, str]) -> "NodeSpec":
        """Set the scoped blackboard key of each field (the loader does this)."""
        self._keys = dict(keys)
        return self

    def cross_check(self, task: Any) -> list[tuple[str, str]]:
        """Checks against the whole task (scene objects, safety limits) before the first tick.

        ``task`` is a :class:`bt_manip.spec.loader.TaskCheck`. Return (field, message) pairs.
        """
        return []

    def children_specs(self) -> tuple["NodeSpec", ...]:
        """Child nodes in tick order (the values of :attr:`node_fields`)."""
        out: list[NodeSpec] = []
        for fname in self.node_fields:
            value = getattr(self, fname)
            if isinstance(value, (tuple, list)):
                out.extend(value)
            elif value is not None:
                out.append(value)
        return tuple(out)

    def walk(self) -> Iterator["NodeSpec"]:
        """Depth-first, in tick order."""
        yield self
        for c in self.children_specs():
            yield from c.walk()


class CompositeSpec(NodeSpec):
    category: ClassVar[str] = "composite"
    node_fields: ClassVar[tuple[str, ...]] = ("children",)
    children: tuple[NodeSpec, ...] = Field(..., min_length=1, description="Child nodes, in order.")


class DecoratorSpec(NodeSpec):
    category: ClassVar[str] = "decorator"
    node_fields: ClassVar[tuple[str, ...]] = ("child",)
    child: NodeSpec = Field(..., description="The decorated node.")
