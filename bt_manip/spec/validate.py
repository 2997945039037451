"""Validate plain data against a pydantic model, reporting errors at their YAML positions."""

from __future__ import annotations

import difflib
from typing import TYPE_CHECKING, Any, TypeVar

import pydantic
from pydantic import BaseModel

from ..errors import Diagnostic, TaskError, did_you_mean, format_path
from ..yamlpos import Doc, Path_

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


def describe(err: dict, model_fields: list[str] | None = None) -> str:
    """A short human message for one pydantic error."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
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
        return f"must be {bounds[kind]} {limit} (got {_show(got)})"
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
    for part in loc[:-1]:
        if isinstance(cur, type) and issubclass(cur, BaseModel) and isinstance(part, str):
            info = cur.model_fields.get(part)
            if info is None:
                # A discriminated-union tag (e.g. 'cylinder'): try to find the member by tag.
                return None
            cur = _inner_model(info.annotation)
        else:
            continue
    if isinstance(cur, type) and issubclass(cur, BaseModel):
        return list(cur.model_fields)
    return None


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
    for err in errors:
        loc = tuple(err["loc"])
        if err["type"] == "missing" and loc in misspelt:
            continue
        rel, complete = _resolve_loc(data, loc)
        path = tuple(base) + tuple(rel)
        shown = shown_base + tuple(rel)
        fields = _fields_at(model, loc)
        if err["type"] == "extra_forbidden":
            pos = doc.key_pos(path)
        elif err["type"] == "missing":
            pos = doc.pos(path)
            shown = shown + (loc[-1],)
        else:
            pos = doc.pos(path)
        message = describe(err, fields)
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
