"""Validate plain data against a pydantic model, reporting errors at their YAML positions."""

from __future__ import annotations

import difflib
import math
import typing
from typing import TYPE_CHECKING, Any, TypeVar

import pydantic
from pydantic import BaseModel

from ..errors import Diagnostic, TaskError, did_you_mean, format_path
from ..yamlpos import Doc, Path_
from .base import BB_REF_PATTERN, _bb_markers, bb_ref_hint, unquoted_key

if TYPE_CHECKING:  # pragma: no cover
    from .source import Src

M = TypeVar("M", bound=BaseModel)


def _resolve_loc(data: Any, loc: tuple) -> tuple[list, bool]:
    """Follow a pydantic ``loc`` through ``data``; skip parts that are union tags or wrappers.

    Returns the path of parts that exist in the data, and whether the whole ``loc`` matched.
    """
    path: list = []
    cur = data
    complete = True
    for part in loc:
        if isinstance(cur, dict) and isinstance(part, str) and part in cur:
            path.append(part)
            cur = cur[part]
        elif isinstance(cur, list) and isinstance(part, int) and 0 <= part < len(cur):
            path.append(part)
            cur = cur[part]
        else:
            complete = False
    return path, complete


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _field_name(loc: tuple) -> str:
    """The name of the field an error is about (the last name in its location)."""
    return next((str(p) for p in reversed(loc) if isinstance(p, str)), "")


def _unit_hint(field: str, got: Any, limit: Any, upper: bool = False) -> tuple[str, str]:
    """(unit, hint) for a value out of range: the unit from the field name's suffix, and a hint
    when the value looks like centimetres or millimetres for metres, or degrees for radians
    (``upper``: ``limit`` is an upper bound; a reading above it is left out)."""
    from ..catalog import unit_of

    unit = unit_of(field) or ""
    if not isinstance(got, (int, float)) or isinstance(got, bool) or not isinstance(limit, (int, float)):
        return unit, ""
    if unit == "m" and abs(got) >= 10 * max(abs(limit), 1e-9) and abs(got) >= 2:
        # centimetres are as likely as millimetres: both readings, or the one within an upper limit
        readings = [(u, got / d) for u, d in (("cm", 100), ("mm", 1000))]
        if upper and any(abs(v) <= abs(limit) for _, v in readings):
            readings = [(u, v) for u, v in readings if abs(v) <= abs(limit)]
        text = ", ".join(f"{got:g} {u}{' would be' if i == 0 else ''} {v:g}" for i, (u, v) in enumerate(readings))
        return unit, f"; lengths are in metres: {text}"
    if unit == "rad" and abs(got) > 6.3:
        return unit, f"; angles are in radians: {got:g} deg would be {math.radians(got):.4g}"
    return unit, ""


def describe(err: dict, model_fields: list[str] | None = None, n_values: int | None = None,
             bb_field: bool = False) -> str:
    """A short human message for one pydantic error (``n_values``: how many values a fixed-length
    list at the error's place takes, when known; ``bb_field``: the field holds a blackboard key)."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
    if bb_field and kind == "string_type" and unquoted_key(got) is not None:
        return bb_ref_hint(got)
    if kind == "string_pattern_mismatch" and ctx.get("pattern") == BB_REF_PATTERN and bb_ref_hint(got):
        return bb_ref_hint(got)
    if kind == "missing" and isinstance(err["loc"][-1], int):
        n = f"{n_values} values" if n_values else f"at least {err['loc'][-1] + 1} values"
        return f"expected {n} (got {len(got) if isinstance(got, (list, tuple)) else _show(got)}: {_show(got)})"
    if kind == "too_long" and ctx.get("field_type") == "Tuple":
        return f"expected {ctx.get('max_length')} values (got {ctx.get('actual_length')}: {_show(got)})"
    if kind == "extra_forbidden":
        key = err["loc"][-1]
        hint = did_you_mean(str(key), model_fields or [])
        allowed = f"; allowed: {', '.join(model_fields)}" if model_fields and not hint else ""
        return f"unknown key '{key}'{hint}{allowed}"
    if kind == "missing":
        return f"missing required key '{err['loc'][-1]}'"
    bounds = {
        "greater_than": ">",
        "greater_than_equal": ">=",
        "less_than": "<",
        "less_than_equal": "<=",
    }
    if kind in bounds:
        limit = next(iter(ctx.values()))
        unit, hint = _unit_hint(_field_name(tuple(err["loc"])), got, limit, kind.startswith("less"))
        u = f" {unit}" if unit else ""
        return f"must be {bounds[kind]} {limit}{u} (got {_show(got)}{u}){hint}"
    if kind == "finite_number":
        return f"must be a finite number (got {_show(got)})"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected an integer (got {_show(got)})"
    if kind in ("float_type", "float_parsing"):
        return f"expected a number (got {_show(got)})"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false (got {_show(got)})"
    if kind in ("string_type",):
        return f"expected a string (got {_show(got)})"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list (got {_show(got)})"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping (got {_show(got)})"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')} (got {_show(got)})"
    if kind == "string_pattern_mismatch":
        return f"does not match the pattern {ctx.get('pattern')!r} (got {_show(got)})"
    if kind in ("too_short", "too_long"):
        return f"{err['msg'].lower()} (got {_show(got)})"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    if kind == "union_tag_invalid":
        return f"unknown {ctx.get('discriminator', 'kind')} {ctx.get('tag')!r}; expected one of {ctx.get('expected_tags')}"
    return f"{err['msg'][0].lower()}{err['msg'][1:]} (got {_show(got)})"


def _fields_at(model: type[BaseModel], loc: tuple) -> list[str] | None:
    """Field names of the (sub)model that owns ``loc[-1]``, for did-you-mean on unknown keys."""
    cur: Any = model
    members: list = []
    for part in loc[:-1]:
        if isinstance(cur, type) and issubclass(cur, BaseModel) and isinstance(part, str):
            info = cur.model_fields.get(part)
            if info is None:
                # A discriminated-union tag (e.g. 'cylinder'): the member whose tag it is.
                tagged = [m for m in members if part in _tags(m)]
                if not tagged:
                    return None
                cur, members = tagged[0], []
                continue
            members = _models_in(info.annotation)
            cur = _inner_model(info.annotation)
        else:
            continue
    if isinstance(cur, type) and issubclass(cur, BaseModel):
        return list(cur.model_fields)
    return None


def _is_bb_field(model: type[BaseModel], loc: tuple) -> bool:
    """True when ``loc`` ends at a field that holds a blackboard key (``BBRead``, ``BBWrite``...)."""
    cur: Any = model
    info = None
    for part in loc:
        if isinstance(cur, type) and issubclass(cur, BaseModel) and isinstance(part, str):
            info = cur.model_fields.get(part)
            if info is None:
                continue
            cur = _inner_model(info.annotation)
        else:
            info = None
    return info is not None and any(True for _ in _bb_markers(info.metadata, info.annotation))


def _tuple_len(model: type[BaseModel], loc: tuple) -> int | None:
    """Length of the fixed-length tuple field at ``loc`` (a field of ``model`` or of a sub-model)."""
    cur: Any = model
    ann = None
    for part in loc:
        if isinstance(cur, type) and issubclass(cur, BaseModel) and isinstance(part, str):
            info = cur.model_fields.get(part)
            if info is None:
                continue
            ann = info.annotation
            cur = _inner_model(ann)
    for a in (ann, *typing.get_args(ann)):  # tuple[float, float] or tuple[...] | None
        if typing.get_origin(a) is tuple:
            args = typing.get_args(a)
            if args and Ellipsis not in args:
                return len(args)
    return None


def _models_in(annotation: Any) -> list:
    """Every pydantic model in an annotation (the members of a union, inside lists and Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]


def _tags(model: type[BaseModel]) -> set[str]:
    """The literal values of a model's fields (its discriminator tags, e.g. shape 'cylinder')."""
    out: set[str] = set()
    for info in model.model_fields.values():
        if typing.get_origin(info.annotation) is typing.Literal:
            out.update(str(a) for a in typing.get_args(info.annotation))
    return out


def _inner_model(annotation: Any) -> Any:
    import typing

    args = typing.get_args(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in args:
        inner = _inner_model(arg)
        if inner is not None:
            return inner
    return None


def diagnostics_from(
    exc: pydantic.ValidationError,
    data: Any,
    doc: "Doc | Src",
    base: Path_,
    model: type[BaseModel],
    display: Path_ | None = None,
) -> list[Diagnostic]:
    """One positioned diagnostic per pydantic error.

    ``doc`` is a :class:`Doc` or a :class:`~bt_manip.spec.source.Src` (a subtree body, where some
    values came in through parameters); ``base`` is the path of ``data`` in it. ``display`` is the
    path shown in messages (default ``base``): the path in the task tree for subtree bodies.
    """
    from .source import Src

    out = []
    shown_base = tuple(base if display is None else display)
    errors = exc.errors(include_url=False)
    # A misspelt key gives 'unknown key' and, for a required field, 'missing': keep only the first.
    misspelt = set()
    for err in errors:
        if err["type"] == "extra_forbidden":
            fields = _fields_at(model, tuple(err["loc"])) or []
            close = difflib.get_close_matches(str(err["loc"][-1]), fields, n=1, cutoff=0.6)
            if close:
                misspelt.add(tuple(err["loc"][:-1]) + (close[0],))
    short_lists = set()
    for err in errors:
        loc = tuple(err["loc"])
        if err["type"] == "missing" and loc in misspelt:
            continue
        n_values = None
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            # A list too short for a fixed-length field: one message for the field, not one per
            # missing value, at the list itself.
            if loc[:-1] in short_lists:
                continue
            short_lists.add(loc[:-1])
            n_values = _tuple_len(model, loc[:-1])
        rel, complete = _resolve_loc(data, loc)
        path = tuple(base) + tuple(rel)
        shown = shown_base + tuple(rel)
        fields = _fields_at(model, loc)
        if err["type"] == "extra_forbidden":
            pos = doc.key_pos(path)
        elif err["type"] == "missing" and not isinstance(loc[-1], int):
            pos = doc.pos(path)
            shown = shown + (loc[-1],)
        else:
            pos = doc.pos(path)
        message = describe(err, fields, n_values, _is_bb_field(model, loc))
        if isinstance(doc, Src):
            message += doc.note(path)
        out.append(Diagnostic(pos, format_path(shown), message))
    return out


def validate(model: type[M], data: Any, doc: "Doc | Src", base: Path_ = (), display: Path_ | None = None) -> M:
    """``model.model_validate(data)``, with errors turned into a positioned :class:`TaskError`."""
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        raise TaskError(diagnostics_from(exc, data, doc, base, model, display)) from None
