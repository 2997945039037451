"""What ``bt skills`` prints: every node kind with its fields, types, units, defaults, keys and docs."""

from __future__ import annotations

import typing
from typing import Any

from pydantic_core import PydanticUndefined

from .registry import NodeType, Registry

_UNITS = {"_m": "m", "_mps": "m/s", "_mps2": "m/s^2", "_n": "N", "_nm": "N m", "_s": "s", "_rad": "rad",
          "_radps": "rad/s", "_kg": "kg", "_hz": "Hz", "_npm": "N/m"}


def unit_of(field_name: str) -> str | None:
    for suffix, unit in sorted(_UNITS.items(), key=lambda kv: -len(kv[0])):
        if field_name.endswith(suffix):
            return unit
    return None


def _type_name(ann: Any) -> str:
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _type_name(typing.get_args(ann)[0])
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(ann))
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return " | ".join(_type_name(a) for a in typing.get_args(ann))
    if origin in (tuple, list):
        args = typing.get_args(ann)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list[{_type_name(args[0])}]"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if ann is type(None):
        return "null"
    return getattr(ann, "__name__", str(ann))


def describe_kind(nt: NodeType) -> dict:
    fields = []
    bb = nt.spec.bb_fields()
    for fname, info in nt.spec.model_fields.items():
        if fname in ("children", "child"):
            continue
        default = info.default if info.default is not PydanticUndefined else None
        if info.default_factory is not None:
            default = info.default_factory()
        fields.append({
            "name": fname,
            "type": "blackboard key" if fname in bb else _type_name(info.annotation),
            "unit": unit_of(fname),
            "required": info.is_required(),
            "default": default,
            "blackboard": bb.get(fname),
            "description": info.description or "",
        })
    return {
        "kind": nt.kind,
        "category": nt.category,
        "motion": nt.motion,
        "source": nt.source,
        "reads": [f for f, a in bb.items() if a == "read"],
        "writes": [f for f, a in bb.items() if a == "write"],
        "fields": fields,
        "doc": nt.doc,
    }


def catalog(registry: Registry) -> dict:
    return {
        "nodes": [describe_kind(nt) for nt in registry.nodes()],
        "criteria": [
            {"kind": ct.kind, "doc": ct.doc, "source": ct.source,
             "fields": [{"name": f, "type": _type_name(i.annotation), "unit": unit_of(f),
                         "required": i.is_required(),
                         "default": None if i.default is PydanticUndefined else i.default,
                         "description": i.description or ""} for f, i in ct.spec.model_fields.items()]}
            for ct in registry.criteria()
        ],
    }


def format_catalog(cat: dict) -> str:
    out = []
    for n in cat["nodes"]:
        tag = f"{n['category']}{', motion (Safety-wrapped)' if n['motion'] else ''}"
        src = "" if n["source"] == "builtin" else f", from {n['source']}"
        out.append(f"{n['kind']}  [{tag}{src}]")
        for line in (n["doc"] or "").splitlines():
            out.append(f"    {line}".rstrip())
        for f in n["fields"]:
            unit = f" [{f['unit']}]" if f["unit"] else ""
            req = "required" if f["required"] else f"default {f['default']!r}"
            bb = f" ({f['blackboard']}s the key)" if f["blackboard"] else ""
            out.append(f"    - {f['name']}: {f['type']}{unit}, {req}{bb}. {f['description']}".rstrip())
        out.append("")
    out.append("success criteria")
    for c in cat["criteria"]:
        out.append(f"  {c['kind']}: {c['doc'].splitlines()[0] if c['doc'] else ''}")
        for f in c["fields"]:
            unit = f" [{f['unit']}]" if f["unit"] else ""
            req = "required" if f["required"] else f"default {f['default']!r}"
            out.append(f"    - {f['name']}: {f['type']}{unit}, {req}. {f['description']}".rstrip())
    return "\n".join(out)
