"""JSON schema of task files, generated from the registry (editors validate and complete with it).

Task files point at it with a first line ``# yaml-language-server: $schema=../task.schema.json``.
The same schema accepts library files (``include:`` targets: ``subtrees`` without ``task``/``tree``).
Inside a subtree's ``tree``, every field may also be a parameter reference (``$force_n``).
Generated with the task's plugins and subtrees when a task is given (``bt schema --task T``).
"""

from __future__ import annotations

import copy
import typing
from typing import Any

from .registry import NodeType, Registry
from .safety.limits import LIMITS, SafetySpec
from .spec.task import TaskHeader

_NODE = "#/$defs/node"
_BODY_NODE = "#/$defs/body_node"
_IDENT = "^[A-Za-z_][A-Za-z0-9_]*$"
#: A parameter reference inside a subtree body.
PARAM_REF = {"type": "string", "pattern": r"^\$[A-Za-z_][A-Za-z0-9_]*$|\$\{",
             "description": "A parameter of the enclosing subtree: $name (or text with ${name})."}
_PARAM_TYPES = ["str", "int", "float", "bool", "key", "list", "any"]


def _strip_titles(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _strip_titles(v) for k, v in obj.items() if k != "title" or not isinstance(v, str)}
    if isinstance(obj, list):
        return [_strip_titles(v) for v in obj]
    return obj


def _model_schema(model, defs: dict) -> dict:
    schema = copy.deepcopy(model.model_json_schema(ref_template="#/$defs/{model}"))
    for name, d in schema.pop("$defs", {}).items():
        defs.setdefault(name, _strip_titles(d))
    return _strip_titles(schema)


def _first_paragraph(doc: str) -> str:
    return doc.split("\n\n")[0].replace("\n", " ") if doc else ""


def node_body_schema(nt: NodeType, defs: dict, in_body: bool = False) -> dict:
    """Schema of the body of one node kind (``{kind: BODY}``)."""
    schema = _model_schema(nt.spec, defs)
    props = schema.get("properties", {})
    ref = {"$ref": _BODY_NODE if in_body else _NODE}
    for fname in nt.spec.node_fields:
        desc = props.get(fname, {}).get("description", "")
        if typing.get_origin(nt.spec.model_fields[fname].annotation) in (tuple, list):
            props[fname] = {"type": "array", "items": ref, "minItems": 1, "description": desc or "Child nodes, in order."}
        else:
            props[fname] = dict(ref, description=desc) if desc else dict(ref)
    if in_body:
        for fname, p in list(props.items()):
            if fname not in nt.spec.node_fields:
                props[fname] = {"anyOf": [p, {"$ref": "#/$defs/param_ref"}], "description": p.get("description", "")}
    schema["description"] = _first_paragraph(nt.doc)
    if nt.category == "composite" and nt.spec.node_fields == ("children",):
        return {"anyOf": [{"type": "array", "items": ref, "minItems": 1}, schema]}
    if nt.category == "leaf":
        return {"anyOf": [schema, {"type": "null"}]}
    return schema


def _node_variants(registry: Registry, defs: dict, in_body: bool, subtrees: dict | None) -> list[dict]:
    variants = []
    leaves = []
    written = [nt for nt in registry.nodes() if nt.spec.written]
    for nt in written:
        variants.append({
            "type": "object",
            "properties": {nt.kind: node_body_schema(nt, defs, in_body)},
            "required": [nt.kind],
            "additionalProperties": False,
            "description": _first_paragraph(nt.doc) + (" [motion: runs under a Safety decorator]" if nt.motion else ""),
        })
        if nt.category == "leaf":
            leaves.append(nt.kind)
    variants.append({"type": "string", "enum": leaves, "description": "A leaf with default fields."})
    if subtrees:
        for name, info in subtrees.items():
            params = info["params"]
            props = {"name": {"type": "string", "description": "Display name of this use."}}
            required = []
            for pname, p in params.items():
                props[pname] = {"description": f"{p['type']}" + (f": {p['description']}" if p["description"] else "")}
                if not p["has_default"]:
                    required.append(pname)
            body = {"type": "object", "properties": props, "additionalProperties": False}
            if required:
                body["required"] = required
            variants.append({"type": "object", "properties": {name: body if required else
                                                                {"anyOf": [body, {"type": "null"}]}},
                             "required": [name], "additionalProperties": False,
                             "description": f"Subtree {info['signature']}: {info['description']}".rstrip(": ")})
    else:
        kinds = [nt.kind for nt in registry.nodes()]
        variants.append({
            "type": "object", "minProperties": 1, "maxProperties": 1,
            "propertyNames": {"pattern": _IDENT, "not": {"enum": kinds}},
            "additionalProperties": {"anyOf": [{"type": "object"}, {"type": "null"}]},
            "description": "A use of a subtree defined under 'subtrees:' (here or in an included file): "
                           "{name: {param: value, ...}}.",
        })
    return variants


def _safety_schema(defs: dict) -> dict:
    safety = _model_schema(SafetySpec, defs)
    for fname, lim in LIMITS.items():
        prop = safety.get("properties", {}).get(fname)
        if prop is not None:
            prop["maximum" if lim.tighten == "max" else "minimum"] = lim.default
    return safety


def task_schema(registry: Registry, subtrees: dict[str, dict] | None = None) -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of task and library files for this registry.

    ``subtrees``: name -> :meth:`~bt_manip.spec.subtrees.SubtreeDef.describe` of one task, to list its
    subtrees as node kinds (otherwise any other one-key mapping is accepted as a subtree use).
    """
    defs: dict[str, Any] = {"param_ref": PARAM_REF}
    defs["node"] = {"anyOf": _node_variants(registry, defs, False, subtrees)}
    defs["body_node"] = {"anyOf": _node_variants(registry, defs, True, subtrees)}
    crit_variants = []
    for ct in registry.criteria():
        s = _model_schema(ct.spec, defs)
        crit_variants.append({"type": "object", "properties": {ct.kind: s}, "required": [ct.kind],
                              "additionalProperties": False, "description": ct.doc})
    defs["criterion"] = {"anyOf": crit_variants}
    defs["param"] = {
        "anyOf": [
            {"type": "string", "enum": _PARAM_TYPES, "description": "A required parameter of this type."},
            {"type": "object", "properties": {
                "type": {"type": "string", "enum": _PARAM_TYPES},
                "default": {"description": "Value when a use does not give one (makes the parameter optional)."},
                "description": {"type": "string"}},
             "additionalProperties": False},
        ],
    }
    defs["subtree"] = {
        "type": "object",
        "properties": {
            "description": {"type": "string"},
            "params": {"type": "object", "propertyNames": {"pattern": _IDENT, "not": {"const": "name"}},
                       "additionalProperties": {"$ref": "#/$defs/param"}},
            "tree": {"$ref": _BODY_NODE},
        },
        "required": ["tree"],
        "additionalProperties": False,
    }
    header = _model_schema(TaskHeader, defs)
    props = header["properties"]
    props["tree"] = {"$ref": _NODE, "description": "The root node."}
    props["success"] = {"type": "array", "items": {"$ref": "#/$defs/criterion"},
                        "description": props.get("success", {}).get("description", "")}
    props["safety"] = _safety_schema(defs)
    props["subtrees"] = {"type": "object", "propertyNames": {"pattern": _IDENT},
                         "additionalProperties": {"$ref": "#/$defs/subtree"},
                         "description": props["subtrees"].get("description", "")}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://bt-manip.invalid/task.schema.json",
        "title": "bt_manip task",
        "description": "A bt_manip task file, or a library of subtrees for 'include:'.",
        "type": "object",
        "properties": props,
        "anyOf": [
            {"required": ["task", "tree"]},
            {"required": ["subtrees"], "not": {"anyOf": [{"required": ["task"]}, {"required": ["tree"]}]}},
        ],
        "additionalProperties": False,
        "$defs": defs,
    }
