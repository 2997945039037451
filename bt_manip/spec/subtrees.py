"""Subtrees with parameters, and the files they are included from.

A task (or a library file it includes) defines named subtrees::

    subtrees:
      pick:
        description: Find an object, grasp it from the top and lift it.
        params:
          object: str                                  # required
          force_n: {type: float, default: 20.0}         # optional
          grasp_out: {type: key, default: "{grasp}"}    # a blackboard key
        tree:
          sequence:
            - detect_object: {target: $object, output: "{est}"}
            - plan_grasp: {object: "{est}", output: $grasp_out}
            ...

and uses them like any node: ``pick: {object: cup, grasp_out: "{g1}"}``.

Parameter references, inside a subtree's ``tree``:

* a value that is exactly ``$name`` is replaced by the parameter's value, keeping its type;
* inside a longer string, ``${name}`` is replaced by the value as text (``name: "pick ${object}"``);
* ``$$`` is a literal ``$``.

Blackboard keys: every key written literally in a subtree body is local to each use (two uses never
clash); a key given through a ``key`` parameter is the caller's key, so results can be passed out
(``grasp_out: "{g1}"``) and inputs in. A ``key`` parameter's default is a local key of the use.
"""

from __future__ import annotations

import copy
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import pydantic
from pydantic import Field, PrivateAttr

from ..errors import Diagnostic, SourcePos, TaskError, did_you_mean, format_path
from ..yamlpos import Doc, Path_, load
from .base import BB_REF_PATTERN, DecoratorSpec, bb_ref_hint
from .source import Origin, Src

#: Parameter types and what they accept.
PARAM_TYPES = {
    "str": "a string",
    "int": "an integer",
    "float": "a number",
    "bool": "true or false",
    "key": 'a blackboard key such as "{grasp}"',
    "list": "a list",
    "any": "any value",
}
_KEY = re.compile(BB_REF_PATTERN)
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_WHOLE_REF = re.compile(r"^\$([A-Za-z_][A-Za-z0-9_]*)$")
_IN_TEXT = re.compile(r"\$\$|\$\{([A-Za-z_][A-Za-z0-9_]*)\}")
#: Argument names a subtree use accepts besides its parameters.
USE_KEYS = ("name",)
_DEF_KEYS = ("description", "params", "tree")
_PARAM_KEYS = ("type", "default", "description")


def type_error(ptype: str, value: Any) -> str | None:
    """None if ``value`` fits the parameter type, else what was expected."""
    ok = {
        "str": isinstance(value, str),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": isinstance(value, (int, float)) and not isinstance(value, bool),
        "bool": isinstance(value, bool),
        "key": isinstance(value, str) and bool(_KEY.match(value)),
        "list": isinstance(value, list),
        "any": True,
    }[ptype]
    if ok:
        return None
    if ptype == "key" and bb_ref_hint(value):
        return bb_ref_hint(value)
    return f"expected {PARAM_TYPES[ptype]} (got {value!r})"


def infer_type(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (int, float)):
        return "float"
    if isinstance(value, str):
        return "key" if _KEY.match(value) else "str"
    if isinstance(value, list):
        return "list"
    return "any"


@dataclass
class ParamDef:
    name: str
    type: str
    has_default: bool
    default: Any
    description: str
    pos: SourcePos
    #: Document path of the default value (for positions of substituted defaults).
    default_path: Path_ | None


@dataclass
class SubtreeDef:
    name: str
    description: str
    params: dict[str, ParamDef]
    doc: Doc
    path: Path_  # ('subtrees', name) in doc
    pos: SourcePos
    ok: bool = True

    @property
    def tree_path(self) -> Path_:
        return tuple(self.path) + ("tree",)

    def tree_data(self) -> Any:
        return self.doc.data["subtrees"][self.name]["tree"]

    def describe(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "signature": self.signature(),
            "defined_at": str(self.pos),
            "params": {p.name: {"type": p.type, "has_default": p.has_default, "default": p.default,
                                "description": p.description} for p in self.params.values()},
        }

    def signature(self) -> str:
        parts = []
        for p in self.params.values():
            parts.append(f"{p.name}: {p.type}" + (f" = {p.default!r}" if p.has_default else ""))
        return f"{self.name}({', '.join(parts)})"


@dataclass
class Library:
    """Every subtree visible to a task: its own and those of the files it includes."""

    subtrees: dict[str, SubtreeDef] = field(default_factory=dict)
    #: Files read for the task (the task first, then includes), for messages and tools.
    files: list[str] = field(default_factory=list)


def _err(doc: Doc, path: Path_, message: str, at_key: bool = False) -> Diagnostic:
    pos = doc.key_pos(path) if at_key else doc.pos(path)
    return Diagnostic(pos, format_path(path), message)


def parse_defs(doc: Doc, data: dict, taken: set[str], lib: Library, errors: list[Diagnostic]) -> None:
    """Read the ``subtrees:`` mapping of one file into ``lib``. ``taken``: node kinds of the registry."""
    block = data.get("subtrees")
    if block is None:
        return
    if not isinstance(block, dict):  # the file's header check reports it
        return
    for name, body in block.items():
        path = ("subtrees", name)
        if not isinstance(name, str) or not _IDENT.match(name):
            errors.append(_err(doc, path, f"subtree name {name!r} must be an identifier (letters, digits, _)", True))
            continue
        if name in taken or name == "subtree":
            errors.append(_err(doc, path, f"subtree '{name}' has the name of a node kind; choose another name", True))
            continue
        if name in lib.subtrees:
            first = lib.subtrees[name].pos
            errors.append(_err(doc, path, f"subtree '{name}' is already defined at {first}", True))
            continue
        d = _parse_def(doc, name, body, path, errors)
        lib.subtrees[name] = d


def _parse_def(doc: Doc, name: str, body: Any, path: Path_, errors: list[Diagnostic]) -> SubtreeDef:
    d = SubtreeDef(name, "", {}, doc, path, doc.key_pos(path))
    if not isinstance(body, dict):
        errors.append(_err(doc, path, f"subtree '{name}' must be a mapping with 'params' and 'tree'"))
        d.ok = False
        return d
    for key in body:
        if key not in _DEF_KEYS:
            hint = did_you_mean(key, _DEF_KEYS)
            errors.append(_err(doc, path + (key,), f"unknown key '{key}'{hint}; allowed: {', '.join(_DEF_KEYS)}", True))
            d.ok = False
    if "tree" not in body:
        errors.append(_err(doc, path, f"subtree '{name}' has no 'tree'"))
        d.ok = False
    desc = body.get("description", "")
    if not isinstance(desc, str):
        errors.append(_err(doc, path + ("description",), "expected a string"))
    else:
        d.description = desc
    params = body.get("params") or {}
    if not isinstance(params, dict):
        errors.append(_err(doc, path + ("params",), "'params' must be a mapping of parameter names to types"))
        d.ok = False
        return d
    for pname, pdecl in params.items():
        ppath = path + ("params", pname)
        p = _parse_param(doc, pname, pdecl, ppath, errors)
        if p is None:
            d.ok = False
        else:
            d.params[pname] = p
    return d


def _parse_param(doc: Doc, pname: Any, decl: Any, ppath: Path_, errors: list[Diagnostic]) -> ParamDef | None:
    if not isinstance(pname, str) or not _IDENT.match(pname):
        errors.append(_err(doc, ppath, f"parameter name {pname!r} must be an identifier", True))
        return None
    if pname in USE_KEYS:
        errors.append(_err(doc, ppath, f"'{pname}' is reserved (the display name of a use); rename the parameter", True))
        return None
    types = ", ".join(PARAM_TYPES)
    if isinstance(decl, str):
        if decl not in PARAM_TYPES:
            errors.append(_err(doc, ppath, f"unknown parameter type '{decl}'{did_you_mean(decl, PARAM_TYPES)}; "
                                           f"types: {types} (or {{type: ..., default: ...}})"))
            return None
        return ParamDef(pname, decl, False, None, "", doc.key_pos(ppath), None)
    if not isinstance(decl, dict):
        errors.append(_err(doc, ppath, f"a parameter is a type name ({types}) or a mapping "
                                       "{type: ..., default: ..., description: ...}"))
        return None
    ok = True
    for key in decl:
        if key not in _PARAM_KEYS:
            errors.append(_err(doc, ppath + (key,), f"unknown key '{key}'{did_you_mean(key, _PARAM_KEYS)}; "
                                                    f"allowed: {', '.join(_PARAM_KEYS)}", True))
            ok = False
    has_default = "default" in decl
    ptype = decl.get("type")
    if ptype is None:
        if not has_default:
            errors.append(_err(doc, ppath, f"parameter '{pname}' needs a 'type' or a 'default'"))
            return None
        ptype = infer_type(decl["default"])
    elif ptype not in PARAM_TYPES:
        errors.append(_err(doc, ppath + ("type",), f"unknown parameter type {ptype!r}"
                                                   f"{did_you_mean(str(ptype), PARAM_TYPES)}; types: {types}"))
        return None
    if has_default and decl["default"] is not None:
        bad = type_error(ptype, decl["default"])
        if bad:
            errors.append(_err(doc, ppath + ("default",), f"default of parameter '{pname}' ({ptype}): {bad}"))
            ok = False
    desc = decl.get("description", "")
    if not ok:
        return None
    return ParamDef(pname, ptype, has_default, decl.get("default"), desc if isinstance(desc, str) else "",
                    doc.key_pos(ppath), ppath + ("default",) if has_default else None)


def collect_includes(
    doc: Doc, data: dict, file: Path, chain: list[Path], taken: set[str], lib: Library,
    errors: list[Diagnostic], seen: set[Path],
) -> None:
    """Read the files listed under ``include:`` (relative to ``file``), depth-first, into ``lib``."""
    items = data.get("include")
    if items is None:
        return
    if not isinstance(items, list):  # the file's header check reports it
        return
    for i, item in enumerate(items):
        ipath = ("include", i)
        if not isinstance(item, str) or not item:
            errors.append(_err(doc, ipath, f"expected a file path (got {item!r})"))
            continue
        target = Path(os.path.normpath(file.parent / item))
        real = target.resolve()
        if real in [c.resolve() for c in chain]:
            names = " -> ".join(str(c) for c in chain + [target])
            errors.append(_err(doc, ipath, f"include cycle: {names}"))
            continue
        if real.is_dir():
            errors.append(_err(doc, ipath, f"include {item} ({real}) is a directory, not a file"))
            continue
        if not real.is_file():
            errors.append(_err(doc, ipath, f"include file not found: {item} (tried {real})"))
            continue
        from .paths import escape_problem

        escape = escape_problem(real, file, "include file")
        if escape:
            errors.append(_err(doc, ipath, escape))
            continue
        if real in seen:  # included twice through different files: read once
            continue
        seen.add(real)
        try:
            sub = load(target, collect=True)
        except TaskError as exc:
            errors.extend(exc.diagnostics)
            continue
        errors.extend(sub.errors)  # duplicate keys; the rest of the file is still checked
        lib.files.append(str(target))
        sdata = sub.data
        if not isinstance(sdata, dict):
            errors.append(_err(sub, (), "an included file must be a mapping with 'subtrees' (and 'include')"))
            continue
        from .task import LibraryHeader
        from .validate import diagnostics_from

        if "task" in sdata or "tree" in sdata:
            # A task, not a library: one error at the include line, not one per task key.
            errors.append(_err(doc, ipath, f"{item} is a task file (it has "
                               f"{' and '.join(repr(k) for k in ('task', 'tree') if k in sdata)}), not a library: "
                               "include takes files with only 'description', 'include' and 'subtrees'; move the "
                               "subtrees you want to share into a library file (see tasks/lib/pick_place.yaml)"))
            continue
        try:
            LibraryHeader.model_validate(sdata)
        except pydantic.ValidationError as exc:
            for d in diagnostics_from(exc, sdata, sub, (), LibraryHeader):
                if "unknown key" in d.message:
                    d = Diagnostic(d.pos, d.path, d.message + ": an included file holds only 'description', "
                                                              "'include' and 'subtrees'")
                errors.append(d)
        collect_includes(sub, sdata, target, chain + [target], taken, lib, errors, seen)
        parse_defs(sub, sdata, taken, lib, errors)


# -- substitution ------------------------------------------------------------------------------
@dataclass
class Binding:
    """The value of one parameter for one use, and where it came from."""

    value: Any
    origin: Origin


def substitute(
    data: Any, path: Path_, bindings: dict[str, Binding] | None, src: Src, subst: dict,
    errors: list[Diagnostic], where: str,
) -> Any:
    """Copy of ``data`` with parameter references replaced; records replaced paths in ``subst``.

    ``bindings`` is None outside subtree bodies, where any ``$name`` is an error. ``where`` names the
    subtree for messages.
    """
    if isinstance(data, dict):
        return {k: substitute(v, path + (k,), bindings, src, subst, errors, where) for k, v in data.items()}
    if isinstance(data, list):
        return [substitute(v, path + (i,), bindings, src, subst, errors, where) for i, v in enumerate(data)]
    if not isinstance(data, str) or "$" not in data:
        return data
    m = _WHOLE_REF.match(data)
    if m is None and data.startswith("${") and data.endswith("}") and _IDENT.match(data[2:-1]):
        m = re.match(r"^\$\{(.*)\}$", data)
    if m is not None:
        b = _lookup(m.group(1), path, bindings, src, errors, where)
        if b is None:
            return data
        subst[tuple(path)] = b.origin
        return copy.deepcopy(b.value)

    def repl(mm: re.Match) -> str:
        if mm.group(0) == "$$":
            return "$"
        b = _lookup(mm.group(1), path, bindings, src, errors, where)
        return mm.group(0) if b is None else str(b.value)

    return _IN_TEXT.sub(repl, data)


def _lookup(name: str, path: Path_, bindings, src: Src, errors: list[Diagnostic], where: str) -> Binding | None:
    if bindings is None:
        errors.append(src.diag(path, format_path(path), f"'${name}' refers to a subtree parameter, but this is "
                                                        f"not inside a subtree (write '$${name}' for a literal '$')"))
        return None
    b = bindings.get(name)
    if b is None:
        names = ", ".join(bindings) or "none"
        errors.append(src.diag(path, format_path(path), f"unknown parameter '${name}' of subtree '{where}'"
                                                        f"{did_you_mean(name, bindings)}; parameters: {names}"))
    return b


# -- the node a use becomes ----------------------------------------------------------------------
class SubtreeUseSpec(DecoratorSpec):
    """One use of a task-defined subtree, expanded: ``child`` is the subtree's tree with the
    parameters substituted. Written in a task by the subtree's name (``pick: {object: cup}``),
    never as ``subtree:``.
    """

    written: ClassVar[bool] = False

    subtree: str = Field(..., description="Name of the subtree.")
    args: dict[str, Any] = Field(default_factory=dict, description="Parameter values given at the use.")

    #: Key scope of the use's local keys ('pick@1/'), set by the loader.
    _scope: str = PrivateAttr("")
