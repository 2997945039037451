"""JSON schema of task files, generated from the registry (editors validate and complete with it)."""

from __future__ import annotations

import copy
from typing import Any

from .registry import Registry
from .spec.task import TaskHeader

_NODE_REF = {"$ref": "#/$defs/node"}


def _inline_defs(schema: dict, defs: dict) -> dict:
    """Move a model schema's own $defs into the shared ``defs`` (names are unique per model)."""
    for name, d in schema.pop("$defs", {}).items():
        defs.setdefault(name, d)
    return schema


def node_body_schema(nt, defs: dict) -> dict:
    schema = _inline_defs(copy.deepcopy(nt.spec.model_json_schema(ref_template="#/$defs/{model}")), defs)
    props = schema.get("properties", {})
    if nt.category == "composite":
        props["children"] = {"type": "array", "items": _NODE_REF, "minItems": 1,
                             "description": "Child nodes, in order."}
        body = {"anyOf": [{"type": "array", "items": _NODE_REF, "minItems": 1}, schema]}
    elif nt.category == "decorator":
        props["child"] = _NODE_REF
        body = schema
    else:
        body = {"anyOf": [schema, {"type": "null"}]}
    schema.pop("title", None)
    if nt.doc:
        schema["description"] = nt.doc.split("\n\n")[0]
    return body


def task_schema(registry: Registry) -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of a task file for this registry."""
    defs: dict[str, Any] = {}
    node_variants = []
    leaf_names = []
    for nt in registry.nodes():
        node_variants.append({
            "type": "object",
            "properties": {nt.kind: node_body_schema(nt, defs)},
            "required": [nt.kind],
            "additionalProperties": False,
            "description": (nt.doc.split("\n\n")[0] if nt.doc else nt.kind)
            + (" [motion: runs under a Safety decorator]" if nt.motion else ""),
        })
        if nt.category == "leaf":
            leaf_names.append(nt.kind)
    node_variants.append({"type": "string", "enum": leaf_names, "description": "A leaf with default fields."})
    defs["node"] = {"anyOf": node_variants}
    crit_variants = []
    for ct in registry.criteria():
        s = _inline_defs(copy.deepcopy(ct.spec.model_json_schema(ref_template="#/$defs/{model}")), defs)
        s.pop("title", None)
        crit_variants.append({"type": "object", "properties": {ct.kind: s}, "required": [ct.kind],
                              "additionalProperties": False, "description": ct.doc})
    defs["criterion"] = {"anyOf": crit_variants}
    header = _inline_defs(copy.deepcopy(TaskHeader.model_json_schema(ref_template="#/$defs/{model}")), defs)
    from .safety.limits import SafetySpec

    safety = _inline_defs(copy.deepcopy(SafetySpec.model_json_schema(ref_template="#/$defs/{model}")), defs)
    safety.pop("title", None)
    props = header["properties"]
    props["tree"] = _NODE_REF
    props["success"] = {"type": "array", "items": {"$ref": "#/$defs/criterion"}}
    props["safety"] = safety
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://bt-manip.invalid/task.schema.json",
        "title": "bt_manip task",
        "type": "object",
        "properties": props,
        "required": header.get("required", ["task", "tree"]),
        "additionalProperties": False,
        "$defs": defs,
    }
