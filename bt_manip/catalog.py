"""What ``bt skills`` prints: every node kind with its fields, types, units, defaults, keys and docs."""

from __future__ import annotations

import inspect
import re
import typing
from typing import Any

from pydantic_core import PydanticUndefined

from .registry import NodeType, Registry

_UNITS = {"_m": "m", "_mps": "m/s", "_mps2": "m/s^2", "_n": "N", "_nm": "N m", "_s": "s", "_rad": "rad",
          "_radps": "rad/s", "_kg": "kg", "_hz": "Hz", "_npm": "N/m"}


#: Statuses that docstrings name in double backticks; not failure reasons.
_STATUSES = {"SUCCESS", "FAILURE", "RUNNING", "INVALID"}
_REASON_IN_DOC = re.compile(r"``([A-Z][A-Z0-9_]{2,})``")
#: Reasons the framework itself produces (the Safety wrapper, timeouts, failure leaves).
FRAMEWORK_REASONS = {"ESTOP", "HUMAN_BLOCKING", "BLOCKED", "TIMEOUT", "FAILURE"}


def doc_reasons(doc: str) -> list[str]:
    """Failure reason codes a kind's docstring names (``NO_CONTACT``), in order, without statuses."""
    out = []
    for m in _REASON_IN_DOC.finditer(doc or ""):
        r = m.group(1)
        if r not in _STATUSES and r not in out:
            out.append(r)
    return out


def declared_reasons(nt: NodeType) -> tuple[str, ...] | None:
    """The reason codes a kind declares as class data: ``REASONS`` on its behaviour class, or on its
    spec model for a kind built by a factory function; None when it declares none. Read from the
    class itself, not its bases: like its docstring, a subclass states its own reasons."""
    for owner in (nt.behaviour, nt.spec):
        reasons = vars(owner).get("REASONS") if isinstance(owner, type) else None
        if reasons is not None:
            return tuple(reasons)
    return None


def kind_reasons(nt: NodeType) -> list[str]:
    """The failure reasons a kind can leave, in the order its documentation gives them: the
    declared ``REASONS``, or for a kind that declares none, the codes its docstring names."""
    declared = declared_reasons(nt)
    return list(declared) if declared is not None else doc_reasons(nt.doc)


def known_reasons(registry: Registry) -> set[str]:
    """Every reason code that some registered kind declares or documents, plus the framework's own."""
    out = set(FRAMEWORK_REASONS)
    for nt in registry.nodes():
        declared = declared_reasons(nt)
        if declared is not None:
            out.update(declared)
        else:
            out.update(doc_reasons(nt.doc))
            out.update(doc_reasons(nt.spec.__doc__ or ""))
    return out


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


def _bounds(metadata) -> tuple[str, str]:
    lo = hi = ""
    for m in metadata:
        if getattr(m, "gt", None) is not None:
            lo = f"({m.gt:g}"
        if getattr(m, "ge", None) is not None:
            lo = f"[{m.ge:g}"
        if getattr(m, "lt", None) is not None:
            hi = f"{m.lt:g})"
        if getattr(m, "le", None) is not None:
            hi = f"{m.le:g}]"
    return lo, hi


def value_range(info) -> str | None:
    """A field's allowed range in interval notation ('(0, 0.5]', '>= 0'; 'each in [-3, 3]' for the
    values of a fixed-length list), or None when it has none."""
    lo, hi = _bounds(info.metadata)
    each = ""
    if not (lo or hi):
        for a in (info.annotation, *typing.get_args(info.annotation)):
            if typing.get_origin(a) is typing.Annotated:  # an optional constrained value
                lo, hi = _bounds(m for arg in typing.get_args(a)[1:] for m in getattr(arg, "metadata", [arg]))
                break
            if typing.get_origin(a) is tuple and typing.get_args(a):
                item = typing.get_args(a)[0]
                if typing.get_origin(item) is typing.Annotated:
                    lo, hi = _bounds(m for arg in typing.get_args(item)[1:]
                                     for m in getattr(arg, "metadata", [arg]))
                    each = "each in "
                break
    if lo and hi:
        return f"{each}{lo}, {hi}"
    if lo:
        return f"{each}{'>' if lo[0] == '(' else '>='} {lo[1:]}"
    if hi:
        return f"{each}{'<' if hi[-1] == ')' else '<='} {hi[:-1]}"
    return None


def describe_kind(nt: NodeType) -> dict:
    fields = []
    bb = nt.spec.bb_fields()
    bb_types = nt.spec.bb_types()
    for fname, info in nt.spec.model_fields.items():
        if fname in nt.spec.node_fields:
            many = typing.get_origin(info.annotation) in (tuple, list)
            fields.append({"name": fname, "type": "list of nodes" if many else "node", "unit": None,
                           "required": info.is_required(), "default": None, "blackboard": None,
                           "description": info.description or ""})
            continue
        default = info.default if info.default is not PydanticUndefined else None
        if info.default_factory is not None:
            default = info.default_factory()
        fields.append({
            "name": fname,
            "type": (f"blackboard key ({' | '.join(bb_types[fname])})" if fname in bb
                     else _type_name(info.annotation)),
            "unit": unit_of(fname),
            "range": value_range(info),
            "required": info.is_required(),
            "default": default,
            "blackboard": bb.get(fname),
            "value_type": " | ".join(bb_types[fname]) if fname in bb else None,
            "description": info.description or "",
        })
    return {
        "kind": nt.kind,
        "category": nt.category,
        "motion": nt.motion,
        "source": nt.source,
        "reads": [f for f, a in bb.items() if a == "read"],
        "writes": [f for f, a in bb.items() if a == "write"],
        "reasons": kind_reasons(nt),
        "fields": fields,
        "doc": nt.doc,
        "summary": inspect.cleandoc(nt.spec.__doc__ or "").split("\n\n")[0].replace("\n", " "),
    }


def catalog(registry: Registry, subtrees: dict[str, dict] | None = None) -> dict:
    """Every node kind (``nodes``), the task's subtrees when given (``subtrees``), and ``criteria``."""
    return {
        "nodes": [describe_kind(nt) for nt in registry.nodes() if nt.spec.written],
        "subtrees": [
            {**info, "params": [dict(name=p, **pi) for p, pi in info["params"].items()]}
            for info in (subtrees or {}).values()
        ],
        "criteria": [
            {"kind": ct.kind, "doc": ct.doc, "source": ct.source,
             "fields": [{"name": f, "type": _type_name(i.annotation), "unit": unit_of(f),
                         "range": value_range(i), "required": i.is_required(),
                         "default": None if i.default is PydanticUndefined else i.default,
                         "description": i.description or ""} for f, i in ct.spec.model_fields.items()]}
            for ct in registry.criteria()
        ],
    }


def format_catalog(cat: dict) -> str:
    """The plain-text listing of ``bt skills``."""
    out = []
    for n in cat["nodes"]:
        tag = f"{n['category']}{', motion (Safety-wrapped)' if n['motion'] else ''}"
        src = "" if n["source"] == "builtin" else f", from {n['source']}"
        out.append(f"{n['kind']}  [{tag}{src}]")
        if n.get("summary") and n["summary"] not in (n["doc"] or ""):
            out.append(f"    {n['summary']}")
        for line in (n["doc"] or "").splitlines():
            out.append(f"    {line}".rstrip())
        for f in n["fields"]:
            unit = f" [{f['unit']}]" if f["unit"] else ""
            req = "required" if f["required"] else f"default {f['default']!r}"
            bb = f" ({f['blackboard']}s the key)" if f["blackboard"] else ""
            rng = f", range {f['range']}" if f.get("range") else ""
            out.append(f"    - {f['name']}: {f['type']}{unit}{rng}, {req}{bb}. {f['description']}".rstrip())
        keys = [f"reads {', '.join(n['reads'])}" if n["reads"] else "", f"writes {', '.join(n['writes'])}" if n["writes"] else ""]
        if any(keys):
            out.append(f"    blackboard: {'; '.join(k for k in keys if k)}")
        if n.get("reasons"):
            out.append(f"    failure reasons: {', '.join(n['reasons'])}")
        out.append("")
    if cat.get("subtrees"):
        out.append("subtrees of the task")
        for st in cat["subtrees"]:
            out.append(f"  {st['signature']}  (defined at {st['defined_at']})")
            if st.get("description"):
                out.append(f"    {st['description']}")
            for p in st["params"]:
                req = f"default {p['default']!r}" if p["has_default"] else "required"
                out.append(f"    - {p['name']}: {p['type']}, {req}. {p['description']}".rstrip())
        out.append("")
    if cat.get("criteria"):
        out.append("success criteria")
    for c in cat.get("criteria", []):
        summary = " ".join(inspect.cleandoc(c["doc"] or "").split("\n\n")[0].split())
        out.append(f"  {c['kind']}: {summary}")
        for f in c["fields"]:
            unit = f" [{f['unit']}]" if f["unit"] else ""
            req = "required" if f["required"] else f"default {f['default']!r}"
            rng = f", range {f['range']}" if f.get("range") else ""
            out.append(f"    - {f['name']}: {f['type']}{unit}{rng}, {req}. {f['description']}".rstrip())
    return "\n".join(out).rstrip() + "\n"
