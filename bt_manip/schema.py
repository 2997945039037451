"""JSON schema of task files, generated from the registry (editors validate and complete with it).

Task files point at it with a first line ``# yaml-language-server: $schema=../task.schema.json``.
The same schema accepts library files (``include:`` targets: ``subtrees`` without ``task``/``tree``).
Inside a subtree's ``tree``, every field may also be a parameter reference (``$force_n``).
Generated with the plugins and subtrees of the task and library files given (``bt schema --task
T``; a directory gives every file under it): only those subtree names and the registry's kinds are
accepted as node kinds, so an editor flags a misspelt kind. ``task.schema.json`` is made with
``bt schema --task tasks -o task.schema.json``. :func:`scene_schema` is the schema of scene files
(``scene.schema.json``, ``bt schema --scene``).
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


def _kind_description(nt: NodeType) -> str:
    return _first_paragraph(nt.doc) + (" [motion: runs under a Safety decorator]" if nt.motion else "")


def _node_schema(registry: Registry, defs: dict, in_body: bool, subtrees: dict | None) -> dict:
    """A node: a leaf kind alone (``- open_gripper``), or a mapping with exactly one key, a node
    kind or the name of a known subtree. Any other key is an error (``propertyNames`` lists the
    names, so editors complete them and flag a misspelt one)."""
    written = [nt for nt in registry.nodes() if nt.spec.written]
    props: dict[str, Any] = {}
    for nt in written:
        body = node_body_schema(nt, defs, in_body)
        desc = _kind_description(nt)
        props[nt.kind] = dict(body, description=desc, markdownDescription=f"**{nt.kind}** ({nt.category}): "
                              + _first_paragraph(nt.doc) + (" *Motion: runs under a Safety decorator.*"
                                                            if nt.motion else ""))
    for name, info in (subtrees or {}).items():
        if name in props:
            continue
        params = info["params"]
        body_props = {"name": {"type": "string", "description": "Display name of this use."}}
        required = []
        for pname, prm in params.items():
            body_props[pname] = {"description": f"{prm['type']}" + (f": {prm['description']}" if prm["description"] else "")}
            if not prm["has_default"]:
                required.append(pname)
        body: dict[str, Any] = {"type": "object", "properties": body_props, "additionalProperties": False}
        if required:
            body["required"] = required
        if info.get("conflict"):  # defined differently in the files the schema was made from
            body, required = {"type": "object"}, []
            info = dict(info, description=f"defined differently in several files ({info['signature']}, ...)")
        desc = f"Subtree {info['signature']}: {info['description']}".rstrip(": ")
        props[name] = dict(body if required else {"anyOf": [body, {"type": "null"}]}, description=desc,
                           markdownDescription=f"**{name}** (subtree): `{info['signature']}`"
                           + (f" - {info['description']}" if info["description"] else ""))
    leaves = [nt.kind for nt in written if nt.category == "leaf"]
    names = list(props)
    return {"anyOf": [
        {"type": "string", "enum": leaves, "description": "A leaf node with default fields."},
        {"type": "object", "minProperties": 1, "maxProperties": 1,
         "propertyNames": {"enum": names, "description": "A node kind or a subtree name."},
         "properties": props, "additionalProperties": False,
         "description": "A node: {kind: fields}. Kinds: see bt skills; subtree uses: the subtrees the schema "
                        "was made with (bt schema --task DIR)."},
    ], "description": "A node of the tree: a node kind, or a use of a subtree."}


def _safety_schema(defs: dict) -> dict:
    safety = _model_schema(SafetySpec, defs)
    for fname, lim in LIMITS.items():
        prop = safety.get("properties", {}).get(fname)
        if prop is not None:
            prop["maximum" if lim.tighten == "max" else "minimum"] = lim.default
    return safety


def scene_schema() -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of scene files (``sim/*.yaml``), from the scene models."""
    from .plant.scene import SceneSpec

    defs: dict[str, Any] = {}
    schema = _model_schema(SceneSpec, defs)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://bt-manip.invalid/scene.schema.json",
        "title": "bt_manip scene",
        "description": "A bt_manip scene file: the robot, the table, the objects, the camera, people and "
                       "obstacles (docs/scenes.md).",
        **{k: v for k, v in schema.items() if k not in ("title", "description")},
        "$defs": defs,
    }


def task_schema(registry: Registry, subtrees: dict[str, dict] | None = None) -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of task and library files for this registry.

    ``subtrees``: name -> :meth:`~bt_manip.spec.subtrees.SubtreeDef.describe` of the subtrees that
    may be used as node kinds. Every other key of a node is refused: a misspelt kind is an error in
    the editor, and a subtree use is valid only if the schema was made with its definition
    (``bt schema --task DIR`` reads every task and library file under DIR).
    """
    defs: dict[str, Any] = {"param_ref": PARAM_REF}
    defs["node"] = _node_schema(registry, defs, False, subtrees)
    defs["body_node"] = _node_schema(registry, defs, True, subtrees)
    crit_props = {}
    for ct in registry.criteria():
        cs = _model_schema(ct.spec, defs)
        crit_props[ct.kind] = dict(cs, description=ct.doc,
                                   markdownDescription=f"**{ct.kind}** (success criterion): {_first_paragraph(ct.doc)}")
    defs["criterion"] = {"type": "object", "minProperties": 1, "maxProperties": 1,
                         "propertyNames": {"enum": list(crit_props), "description": "A success criterion kind."},
                         "properties": crit_props, "additionalProperties": False,
                         "description": "A success criterion, judged on the plant's ground truth: {kind: fields}."}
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
