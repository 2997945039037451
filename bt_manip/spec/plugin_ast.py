"""Reading a plugin file without running it: its node kinds and their fields, from the source.

``bt validate`` and ``bt schema --task`` check a task's plugin nodes without importing the plugin
(importing runs its code). This module parses the plugin with :mod:`ast` and rebuilds, for every
``registry.register("kind", SpecClass, ...)`` call in its ``register`` function, a stand-in spec
model from the class's annotated fields:

* field names, which are required, defaults, and the types and bounds that are written as plain
  literals (``float``, ``tuple[float, float]``, ``Literal["a", "b"]``, ``Field(0.1, ge=0, le=1)``,
  ``math.pi``, module constants, the task language's ``BBRead``/``BBWriteOf(...)``, ``WorldM`` ...);
* a type it cannot read without running code is taken as "any value", a bound as absent;
* the class's own validators (``@model_validator`` ...) and ``cross_check`` do not run.

So a misspelt or missing field, a value of the wrong type or out of a literal range, and the
blackboard keys a plugin node reads and writes are all checked; the rest is checked by
``--trust-plugins`` (which imports the plugin) or when the task runs.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Optional, Union

import pydantic
from pydantic import BaseModel, ConfigDict, Field

from . import base as _base
from .base import CompositeSpec, DecoratorSpec, NodeSpec, Spec

#: Largest plugin file read (bytes).
MAX_PLUGIN_BYTES = 1_000_000


class StaticProblem(Exception):
    """The plugin cannot be read (a syntax error, no register function)."""


class _Unknown(Exception):
    """An expression that cannot be evaluated without running code."""


_TYPE_NAMES: dict[str, Any] = {
    "float": float, "int": int, "str": str, "bool": bool, "None": None, "Any": Any, "object": Any,
    "tuple": tuple, "list": list, "dict": dict, "set": set, "frozenset": frozenset, "Tuple": tuple,
    "List": list, "Dict": dict, "Literal": Literal, "Optional": Optional, "Union": Union,
    "Annotated": Annotated,
}
_LANG_NAMES = {n: getattr(_base, n) for n in ("BBRead", "BBWrite", "WorldM", "AngleRad", "SceneM", "Rgba", "Unit")}
_LANG_CALLS = {"BBReadOf": _base.BBReadOf, "BBWriteOf": _base.BBWriteOf}
_MATH = {"pi": math.pi, "tau": math.tau, "e": math.e}
_BASES = {"NodeSpec": NodeSpec, "CompositeSpec": CompositeSpec, "DecoratorSpec": DecoratorSpec,
          "Spec": Spec, "BaseModel": Spec}


def _not_run(*_a, **_k):  # pragma: no cover - the builder never builds a checked-only task
    raise RuntimeError("this plugin was read without running it (bt validate); it cannot be built")


class _Reader:
    def __init__(self, tree: ast.Module):
        self.consts: dict[str, ast.expr] = {}
        self.classes: dict[str, ast.ClassDef] = {}
        self.register: ast.FunctionDef | None = None
        for node in tree.body:
            if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
                self.consts[node.targets[0].id] = node.value
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
                self.consts[node.target.id] = node.value
            elif isinstance(node, ast.ClassDef):
                self.classes[node.name] = node
            elif isinstance(node, ast.FunctionDef) and node.name == "register":
                self.register = node
        self.models: dict[str, type[BaseModel] | None] = {}

    # -- values ----------------------------------------------------------------------------------
    def value(self, node: ast.expr, depth: int = 0) -> Any:
        """A literal value: constants, containers, arithmetic, math.pi, module constants."""
        if depth > 20:
            raise _Unknown
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, (ast.Tuple, ast.List)):
            items = [self.value(e, depth + 1) for e in node.elts]
            return tuple(items) if isinstance(node, ast.Tuple) else items
        if isinstance(node, ast.Dict) and None not in node.keys:
            return {self.value(k, depth + 1): self.value(v, depth + 1) for k, v in zip(node.keys, node.values)}
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = self.value(node.operand, depth + 1)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
            a, b = self.value(node.left, depth + 1), self.value(node.right, depth + 1)
            if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b)):
                if isinstance(node.op, ast.Add):
                    return a + b
                if isinstance(node.op, ast.Sub):
                    return a - b
                if isinstance(node.op, ast.Mult):
                    return a * b
                if b != 0:
                    return a / b
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "math":
            if node.attr in _MATH:
                return _MATH[node.attr]
        if isinstance(node, ast.Name) and node.id in self.consts:
            return self.value(self.consts[node.id], depth + 1)
        raise _Unknown

    # -- types -----------------------------------------------------------------------------------
    def type_(self, node: ast.expr | None, depth: int = 0) -> Any:
        """A type annotation; Any for what cannot be read without running code."""
        try:
            return self._type(node, depth)
        except _Unknown:
            return Any

    def _type(self, node: ast.expr | None, depth: int) -> Any:
        if node is None or depth > 20:
            raise _Unknown
        if isinstance(node, ast.Constant) and node.value is None:
            return None
        if isinstance(node, ast.Constant) and isinstance(node.value, str):  # a string annotation
            try:
                return self._type(ast.parse(node.value, mode="eval").body, depth + 1)
            except SyntaxError:
                raise _Unknown from None
        if isinstance(node, ast.Name):
            if node.id in _LANG_NAMES:
                return _LANG_NAMES[node.id]
            if node.id in _TYPE_NAMES:
                return _TYPE_NAMES[node.id]
            if node.id in self.consts:  # a module-level alias: Range = tuple[float, float]
                return self._type(self.consts[node.id], depth + 1)
            raise _Unknown
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.value.id in ("typing", "t") and node.attr in _TYPE_NAMES:
                return _TYPE_NAMES[node.attr]
            raise _Unknown
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitOr):
            return Union[self._type(node.left, depth + 1), self._type(node.right, depth + 1)]  # noqa: UP007  (a typing form)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _LANG_CALLS:
            return _LANG_CALLS[node.func.id](*[self.value(a) for a in node.args])
        if isinstance(node, ast.Subscript):
            origin = self._type(node.value, depth + 1)
            elts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            if origin is Literal:
                return Literal[tuple(self.value(e) for e in elts)]
            if origin is Annotated:
                inner = self._type(elts[0], depth + 1)
                metas = [self._field_info(e) for e in elts[1:]]
                metas = [m for m in metas if m is not None]
                return Annotated[(inner, *metas)] if metas else inner
            args = []
            for e in elts:
                if isinstance(e, ast.Constant) and e.value is Ellipsis:
                    args.append(Ellipsis)
                else:
                    args.append(self._type(e, depth + 1))
            if origin in (tuple, list, dict, set, frozenset, Optional, Union):
                return origin[tuple(args)] if len(args) > 1 else origin[args[0]]
        raise _Unknown

    def _field_info(self, node: ast.expr):
        """``Field(ge=0, ...)`` used as Annotated metadata; None when it is something else."""
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "Field":
            _, kw = self._field_args(node)
            return Field(**kw)
        return None

    def _field_args(self, call: ast.Call) -> tuple[Any, dict]:
        """(default or ..., keyword arguments that could be read) of a ``Field(...)`` call."""
        default: Any = ...
        kw: dict[str, Any] = {}
        if call.args:
            try:
                default = self.value(call.args[0])
            except _Unknown:
                default = None
        for k in call.keywords:
            if k.arg in ("ge", "gt", "le", "lt", "description", "min_length", "max_length", "pattern",
                         "multiple_of"):
                try:
                    kw[k.arg] = self.value(k.value)
                except _Unknown:
                    pass
            elif k.arg == "default":
                try:
                    default = self.value(k.value)
                except _Unknown:
                    default = None
            elif k.arg == "default_factory":
                f = k.value
                name = f.id if isinstance(f, ast.Name) else ""
                default = {"list": [], "dict": {}, "tuple": (), "set": set()}.get(name)
        return default, kw

    # -- models ----------------------------------------------------------------------------------
    def model(self, name: str, depth: int = 0) -> type[BaseModel] | None:
        """The stand-in model of class ``name``; None when its base is not a model we know."""
        if name in self.models:
            return self.models[name]
        self.models[name] = None  # a cycle of bases gives None
        cls = self.classes.get(name)
        if cls is None or depth > 10 or len(cls.bases) != 1:
            return None
        b = cls.bases[0]
        bname = b.id if isinstance(b, ast.Name) else b.attr if isinstance(b, ast.Attribute) else ""
        parent = _BASES.get(bname) or (self.model(bname, depth + 1) if bname in self.classes else None)
        if parent is None:
            return None
        fields: dict[str, Any] = {}
        for stmt in cls.body:
            if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
                continue
            fname = stmt.target.id
            if fname.startswith("_") or (isinstance(stmt.annotation, ast.Subscript)
                                         and getattr(stmt.annotation.value, "id", "") == "ClassVar"):
                continue
            ann = self.type_(stmt.annotation)
            default: Any = ...
            kw: dict[str, Any] = {}
            v = stmt.value
            if v is None:
                default = ...
            elif isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id == "Field":
                default, kw = self._field_args(v)
            else:
                try:
                    default = self.value(v)
                except _Unknown:
                    default = None
            try:
                Field(default, **kw)
            except (TypeError, ValueError):
                kw = {}
            fields[fname] = (ann, Field(default, **kw))
        doc = ast.get_docstring(cls) or ""
        try:
            model = pydantic.create_model(name, __base__=parent, __doc__=doc, **fields)
        except (pydantic.PydanticUserError, TypeError, ValueError, NameError):
            loose = {f: (Any, Field(d.default if d.default is not ... else ...)) for f, (_, d) in fields.items()}
            try:
                model = pydantic.create_model(name, __base__=parent, __doc__=doc, **loose)
            except Exception:  # noqa: BLE001 - a stand-in that cannot be built: the kind is opaque
                return None
        self.models[name] = model
        return model

    def registrations(self) -> list[tuple[str, str, str, bool, int]]:
        """(method, kind, spec class name, motion, line) of every register call in ``register``."""
        out = []
        if self.register is None:
            return out
        for node in ast.walk(self.register):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("register", "register_criterion") and len(node.args) >= 2):
                continue
            kind, spec = node.args[0], node.args[1]
            if not (isinstance(kind, ast.Constant) and isinstance(kind.value, str) and isinstance(spec, ast.Name)):
                continue
            motion = any(k.arg == "motion" and isinstance(k.value, ast.Constant) and k.value.value is True
                         for k in node.keywords)
            out.append((node.func.attr, kind.value, spec.id, motion, node.lineno))
        return out


class _Opaque(NodeSpec):
    """A plugin node whose fields could not be read without running the plugin: any body."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    static_fields_known: ClassVar[bool] = False

    @pydantic.model_validator(mode="before")
    @classmethod
    def _drop(cls, data: Any) -> Any:
        return {k: v for k, v in data.items() if k == "name"} if isinstance(data, dict) else data


def register_static(registry, path: Path, display: str) -> list[str]:
    """Register stand-ins for the kinds the plugin at ``path`` registers, read without running it.

    Returns the kinds whose fields could not be read (their bodies are not checked). Raises
    :class:`StaticProblem` when the file cannot be read or registers nothing it could read.
    """
    from ..registry import RegistryError

    try:
        size = path.stat().st_size
        if size > MAX_PLUGIN_BYTES:
            raise StaticProblem(f"is {size} bytes; plugin files are read up to {MAX_PLUGIN_BYTES}")
        text = path.read_text(encoding="utf-8")
        tree = ast.parse(text, filename=str(path))
    except SyntaxError as exc:
        raise StaticProblem(f"has a syntax error: {exc.msg} (line {exc.lineno} of {path.resolve()})") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise StaticProblem(f"cannot be read: {exc}") from None
    reader = _Reader(tree)
    if reader.register is None:
        raise StaticProblem("defines no function register(registry)")
    opaque = []
    before = registry.current_source
    registry.current_source = f"{display} (read without running it)"
    try:
        for method, kind, cls_name, motion, _line in reader.registrations():
            model = reader.model(cls_name)
            if method == "register_criterion":
                if model is not None:
                    registry.register_criterion(kind, model, _not_run)
                continue
            if model is None or not issubclass(model, NodeSpec):
                model = type(f"Opaque_{kind}", (_Opaque,), {"__doc__": f"Plugin node '{kind}' (not read)."})
                opaque.append(kind)
            model.static_plugin = True
            registry.register(kind, model, _not_run, motion=motion)
    except RegistryError as exc:
        raise StaticProblem(f"register() would be refused: {exc}") from None
    finally:
        registry.current_source = before
    return opaque


def is_static(spec: type) -> bool:
    """True for a stand-in made by :func:`register_static`."""
    return bool(getattr(spec, "static_plugin", False))


__all__ = ["register_static", "is_static", "StaticProblem"]
