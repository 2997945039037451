"""Task file -> :class:`TaskSpec`: positions kept, every mistake reported before the first tick.

Node syntax (every node is a one-key mapping ``{kind: body}``):

* leaf:      ``close_gripper: {max_force_n: 20}`` (an empty body may be ``{}``, nothing, or the
  bare kind as a list item: ``- open_gripper``);
* composite: ``sequence: [child, child]`` or ``sequence: {memory: false, children: [...]}``;
* decorator: ``retry: {attempts: 3, child: {approach: {...}}}``;
* subtree use: ``pick: {object: cup}`` where ``pick`` is defined under ``subtrees:`` (here or in an
  included file, see :mod:`bt_manip.spec.subtrees`).

The loader reads everything in one pass and reports every problem it finds: a broken child does
not hide its parent's own field errors, and the blackboard and cross-node checks run over the parts
that parsed.
"""

from __future__ import annotations

import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pydantic

from ..errors import Diagnostic, SourcePos, TaskError, did_you_mean, did_you_mean_file, format_path
from ..registry import Registry
from ..safety.limits import SafetySpec
from ..yamlpos import Doc, Path_, load
from .base import BB_KEY_PATTERN, BB_REF_PATTERN, VALUE_TYPES, NodeSpec, bb_key, unquoted_key
from .source import Origin, Src, UseSite
from .subtrees import (
    USE_KEYS,
    Binding,
    Library,
    SubtreeUseSpec,
    collect_includes,
    parse_defs,
    substitute,
    type_error,
)
from .task import CriterionUse, LibraryHeader, TaskHeader, TaskSpec
from .validate import diagnostics_from, validate

_KEY = re.compile(BB_REF_PATTERN)
_KEY_NAME = re.compile(BB_KEY_PATTERN)


@dataclass
class TaskCheck:
    """What cross-checks may look at: the safety limits, the scene, and the blackboard."""

    safety: SafetySpec
    scene_objects: set[str] | None  # None when the task has no scene
    scene: Any = None
    #: Initial blackboard values (the task's ``blackboard:``), by key.
    initial: dict[str, Any] = field(default_factory=dict)
    #: Blackboard key -> kinds of the nodes that write it.
    writers: dict[str, list[str]] = field(default_factory=dict)
    #: Failure reason codes that some node of the task can produce.
    reasons: set[str] = field(default_factory=set)
    registry: Registry | None = None
    #: Blackboard key -> the values ``set_value`` nodes write to it (their literals).
    literals: dict[str, list[Any]] = field(default_factory=dict)


class _Unread(set):
    """The objects of a scene that was named but could not be read (its error is reported): every
    name is taken as present, so that nodes are not also reported as lacking a scene."""

    def __contains__(self, name: object) -> bool:
        return True


class Broken(NodeSpec):
    """Stands in for a node that did not parse, so that its parent and the checks still run.

    It remembers the blackboard keys the node would have written, so that later readers are not
    reported as reading unwritten keys.
    """

    def bb_writes(self) -> dict[str, str]:
        return {f"?{i}": k for i, k in enumerate(self._keys.get("writes", ()))}

    def bb_reads(self) -> dict[str, str]:
        return {}

    def children_specs(self) -> tuple[NodeSpec, ...]:
        return tuple(self._keys.get("children", ()))


def _is_list_field(model: type[NodeSpec], fname: str) -> bool:
    ann = model.model_fields[fname].annotation
    return typing.get_origin(ann) in (tuple, list)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _strip_note(message: str) -> str:
    """The message without what differs between two uses of one subtree (scoped keys, use site)."""
    message = re.sub(r" \(the key of this subtree use: [^)]*\)", "", message)
    return re.sub(r" \((?:from parameter|from the default|in subtree) .*$", "", message)


class _Parser:
    def __init__(self, registry: Registry, lib: Library, errors: list[Diagnostic]):
        self.registry = registry
        self.lib = lib
        self.errors = errors
        self.stack: list[str] = []
        self.uses: dict[str, int] = {}
        self._seen: set[tuple[str, str]] = set()

    # -- diagnostics ---------------------------------------------------------------------------
    def add(self, d: Diagnostic) -> None:
        """Record a diagnostic once (a subtree used twice reports a bad body field once)."""
        key = (str(d.pos), _strip_note(d.message))
        if key in self._seen:
            return
        self._seen.add(key)
        self.errors.append(d)

    def add_all(self, ds) -> None:
        for d in ds:
            self.add(d)

    def broken(self, src: Src, dpath: Path_, ipath: Path_, pos: SourcePos, body: Any, model=None,
               children: tuple[NodeSpec, ...] = ()) -> Broken:
        """A placeholder that writes the keys the broken node's body names in its write fields."""
        writes = []
        if isinstance(body, dict):
            fields = model.bb_fields() if model is not None else None
            for k, v in body.items():
                if fields is not None and fields.get(k) != "write":
                    continue
                if isinstance(v, str) and _KEY.match(v):
                    writes.append(src.scope_at(tuple(dpath) + (k,)) + bb_key(v))
                elif unquoted_key(v) is not None:  # {bottle} without quotes: reported as such
                    writes.append(src.scope_at(tuple(dpath) + (k,)) + unquoted_key(v))
        b = Broken().placed("?", pos, format_path(ipath))
        b._keys = {"writes": tuple(writes), "children": tuple(children)}
        return b

    # -- nodes ---------------------------------------------------------------------------------
    def node(self, data: Any, src: Src, dpath: Path_, ipath: Path_) -> NodeSpec:
        if isinstance(data, str):
            kind, body = data, None
            kind_pos = src.pos(dpath)
        elif isinstance(data, dict) and len(data) == 1:
            kind, body = next(iter(data.items()))
            kind_pos = src.key_pos(tuple(dpath) + (kind,))
        elif isinstance(data, dict):
            keys = ", ".join(map(str, data)) or "nothing"
            self.add(src.diag(dpath, format_path(ipath),
                              f"a node is a mapping with exactly one key, its kind (found: {keys})"))
            return self.broken(src, dpath, ipath, src.pos(dpath), None)
        else:
            self.add(src.diag(dpath, format_path(ipath),
                              "expected a node such as 'sequence: [...]' (got "
                              + ("nothing)" if data is None else f"{type(data).__name__} {_short(data)})")))
            return self.broken(src, dpath, ipath, src.pos(dpath), None)
        bd, bi = tuple(dpath) + (kind,), tuple(ipath) + (kind,)
        if kind in self.lib.subtrees:
            return self.use(kind, body, src, bd, bi, kind_pos)
        nt = self.registry.get(kind)
        if nt is None and kind.startswith("$") and any(str(e.pos) == str(kind_pos) for e in self.errors):
            return self.broken(src, bd, bi, kind_pos, body)  # a parameter reference, reported already
        if nt is None or not nt.spec.written:
            written = [k for k in self.registry.kinds() if self.registry.get(k).spec.written]
            hint = did_you_mean(kind, written + list(self.lib.subtrees))
            extra = ("; subtrees are used by their name, e.g. 'pick: {object: cup}'" if nt is not None else "")
            if nt is None and self.registry.unrun:
                extra += (f"; the plugins {', '.join(self.registry.unrun)} were read without running them and "
                          "register no such kind in a form that can be read from their source: "
                          "--trust-plugins imports them")
            if nt is None and self.registry.broken:
                extra += ("; installed plugins that failed to load may provide it: "
                          + "; ".join(d.message for d in self.registry.broken))
            self.add(Diagnostic(kind_pos, format_path(bi), f"unknown node kind '{kind}'{hint}{extra}"
                                + src.note(bd)))
            return self.broken(src, bd, bi, kind_pos, body)
        model = nt.spec
        cat = nt.category
        if body is None:
            body = {}
        list_form = cat == "composite" and isinstance(body, list) and model.node_fields == ("children",)
        if list_form:
            body = {"children": body}
        if not isinstance(body, dict):
            what = "a list of children or a mapping" if cat == "composite" else "a mapping of its fields"
            self.add(src.diag(bd, format_path(bi), f"'{kind}' takes {what} (got {body!r})"))
            return self.broken(src, bd, bi, kind_pos, None)
        values = dict(body)
        for fname in model.node_fields:
            if fname not in values:
                continue
            fd = bd if list_form else bd + (fname,)
            fi = bi if list_form else bi + (fname,)
            raw = values[fname]
            if _is_list_field(model, fname):
                if not isinstance(raw, list):
                    self.add(src.diag(fd, format_path(fi), f"'{fname}' must be a list of nodes"))
                    return self.broken(src, bd, bi, kind_pos, body, model)
                if not raw:
                    self.add(src.diag(fd, format_path(fi), f"'{kind}' needs at least one child"))
                    return self.broken(src, bd, bi, kind_pos, body, model)
                values[fname] = tuple(self.node(c, src, fd + (i,), fi + (i,)) for i, c in enumerate(raw))
            else:
                values[fname] = self.node(raw, src, fd, fi)
        try:
            spec = model.model_validate(values)
        except pydantic.ValidationError as exc:
            diags = diagnostics_from(exc, body, src, bd, model, bi)
            if list_form:  # list-form children have no 'children' segment in the file
                diags = [Diagnostic(d.pos, d.path.replace(f"{kind}.children", kind), d.message) for d in diags]
            self.add_all(diags)
            kids: list[NodeSpec] = []  # the children that parsed still take part in the checks
            for fname in model.node_fields:
                v = values.get(fname)
                kids.extend(v if isinstance(v, tuple) else [v] if isinstance(v, NodeSpec) else [])
            return self.broken(src, bd, bi, kind_pos, body, model, tuple(kids))
        keys = {}
        for fname in model.bb_fields():
            value = getattr(spec, fname)
            if isinstance(value, str) and _KEY.match(value):  # a name-or-key field may hold a name
                keys[fname] = src.scope_at(bd + (fname,)) + bb_key(value)
        spec.scoped(keys)
        spec._loc = (src, bd, bi)
        return spec.placed(kind, kind_pos, format_path(bi))

    def use(self, name: str, body: Any, src: Src, bd: Path_, bi: Path_, kind_pos: SourcePos) -> NodeSpec:
        """Expand one use of subtree ``name``: check its arguments, substitute, parse the body."""
        d = self.lib.subtrees[name]
        if not d.ok:  # the definition's own errors are reported already
            return self.broken(src, bd, bi, kind_pos, None)
        if name in self.stack:
            chain = " -> ".join(self.stack[self.stack.index(name):] + [name])
            self.add(Diagnostic(kind_pos, format_path(bi), f"subtree '{name}' uses itself ({chain}); "
                                "a subtree cannot contain itself" + src.note(bd)))
            return self.broken(src, bd, bi, kind_pos, None)
        if body is None:
            body = {}
        if not isinstance(body, dict):
            self.add(src.diag(bd, format_path(bi), f"a use of subtree '{name}' takes a mapping of its parameters, "
                                                   f"e.g. {d.signature()} (got {body!r})"))
            return self.broken(src, bd, bi, kind_pos, None)
        n_errors = len(self.errors)
        bindings: dict[str, Binding] = {}
        for k, v in body.items():
            apath = bd + (k,)
            if k in USE_KEYS:
                if not isinstance(v, str):
                    self.add(src.diag(apath, format_path(bi + (k,)), f"expected a string (got {v!r})"))
                continue
            p = d.params.get(k)
            if p is None:
                names = ", ".join(d.params) or "none"
                self.add(src.diag(apath, format_path(bi + (k,)), f"unknown parameter '{k}' of subtree '{name}'"
                                  f"{did_you_mean(str(k), d.params)}; parameters: {names} (defined at {d.pos})",
                                  at_key=True))
                continue
            bad = type_error(p.type, v)
            if bad is not None and not (v is None and p.has_default and p.default is None):
                self.add(src.diag(apath, format_path(bi + (k,)),
                                  f"parameter '{k}' of subtree '{name}' is {p.type}: {bad} (declared at {p.pos})"))
                continue
            bindings[k] = Binding(v, Origin(src, apath, k, src.scope_at(apath), "argument"))
        for p in d.params.values():
            if not p.has_default and p.name not in body:
                self.add(Diagnostic(kind_pos, format_path(bi), f"missing required parameter '{p.name}' ({p.type}) "
                                    f"of subtree '{name}'; declared at {p.pos}" + src.note(bd)))
        if len(self.errors) > n_errors:
            self.check_body_alone(name, d, src, bd, bi, kind_pos, body, bindings)
            return self.broken(src, bd, bi, kind_pos, body)
        self.uses[name] = self.uses.get(name, 0) + 1
        scope = f"{src.scope}{name}@{self.uses[name]}/"
        for p in d.params.values():
            if p.name not in bindings:
                dsrc = Src(d.doc, scope)
                bindings[p.name] = Binding(p.default, Origin(dsrc, p.default_path, p.name, scope, "default"))
        body_src = Src(d.doc, scope, {}, UseSite(name, kind_pos, format_path(bi)))
        errs: list[Diagnostic] = []
        tree = substitute(d.tree_data(), d.tree_path, bindings, body_src, body_src.subst, errs, name)
        self.add_all(errs)
        self.stack.append(name)
        try:
            child = self.node(tree, body_src, d.tree_path, bi)
        finally:
            self.stack.pop()
        args = {k: v for k, v in body.items() if k not in USE_KEYS}
        spec = SubtreeUseSpec(child=child, subtree=name, args=args, name=body.get("name") or name)
        spec._loc = (src, bd, bi)
        spec._scope = scope
        return spec.placed("subtree", kind_pos, format_path(bi))

    def check_body_alone(self, name: str, d: Any, src: Src, bd: Path_, bi: Path_, kind_pos: SourcePos,
                         body: dict, bindings: dict[str, Binding]) -> None:
        """The errors of subtree ``name``'s body for a use whose arguments are wrong, so that they
        are reported with the argument errors, not in a later round: the body is parsed with a
        placeholder for each missing or wrong argument, and what the placeholders cause is left
        out (the argument's error says it). The result is dropped; the use stays broken."""
        scope = f"{src.scope}{name}@?/"
        bindings = dict(bindings)
        markers, spots, placeholders = [], set(), []
        for p in d.params.values():
            if p.name in bindings:
                continue
            if p.name not in body and p.has_default:
                dsrc = Src(d.doc, scope)
                bindings[p.name] = Binding(p.default, Origin(dsrc, p.default_path, p.name, scope, "default"))
                continue
            apath = bd + (p.name,) if p.name in body else bd
            origin = Origin(src, apath, p.name, src.scope_at(apath), "argument")
            bindings[p.name] = Binding(None, origin)
            placeholders.append(origin)
            markers.append(f"(from parameter '{p.name}' of subtree '{name}' used at {kind_pos};")
            spots.add(str(src.pos(apath)))
        errors, seen, uses = self.errors, set(self._seen), dict(self.uses)
        self.errors = []
        body_src = Src(d.doc, scope, {}, UseSite(name, kind_pos, format_path(bi)))
        self.stack.append(name)
        try:
            errs: list[Diagnostic] = []
            tree = substitute(d.tree_data(), d.tree_path, bindings, body_src, body_src.subst, errs, name)
            self.add_all(errs)
            # a node that holds a placeholder may fail as a whole (e.g. 'exactly one of ...'): its
            # own errors are left out too
            for path, o in body_src.subst.items():
                if any(o is ph for ph in placeholders):
                    for n in (1, 2):
                        if len(path) - n > len(d.tree_path):
                            spots.add(str(d.doc.pos(path[:-n])))
            self.node(tree, body_src, d.tree_path, bi)
        finally:
            self.stack.pop()
            found, self.errors, self._seen, self.uses = self.errors, errors, seen, uses
        for e in found:
            if str(e.pos) not in spots and not any(m in e.message for m in markers):
                self.add(e)

    # -- success criteria ------------------------------------------------------------------------
    def criterion(self, data: Any, doc: Doc, path: Path_) -> CriterionUse | None:
        if not isinstance(data, dict) or len(data) != 1:
            self.add(doc.error(path, "a success criterion is a one-key mapping such as "
                                     "'object_lifted: {object: cup, min_height_m: 0.1}'").diagnostics[0])
            return None
        kind, body = next(iter(data.items()))
        ct = self.registry.criterion(kind)
        if ct is None:
            hint = did_you_mean(kind, [c.kind for c in self.registry.criteria()])
            self.add(Diagnostic(doc.key_pos(path + (kind,)), format_path(path + (kind,)),
                                f"unknown success criterion '{kind}'{hint}"))
            return None
        try:
            spec = validate(ct.spec, body if body is not None else {}, doc, path + (kind,))
        except TaskError as exc:
            self.add_all(exc.diagnostics)
            return None
        return CriterionUse(kind=kind, spec=spec, src=doc.key_pos(path + (kind,)), path=format_path(path + (kind,)))


# -- checks over the whole tree ----------------------------------------------------------------------
def _field_diag(node: NodeSpec, fname: str, message: str) -> Diagnostic:
    loc = node._loc
    if loc is None:
        return Diagnostic(node.src, f"{node.path}.{fname}", message)
    src, bd, _ = loc
    parts = tuple(int(i) if i else n for n, i in re.findall(r"(\w+)|\[(\d+)\]", fname))
    path = tuple(bd) + parts
    return Diagnostic(src.pos(path), f"{node.path}.{fname}", message + src.note(path))


def _show_key(node: NodeSpec, fname: str, key: str) -> str:
    written = getattr(node, fname, None)
    shown = f"'{written}'" if isinstance(written, str) else f"'{{{key}}}'"
    if "/" in key:
        shown += f" (the key of this subtree use: {key})"
    return shown


def _noun(t: str) -> str:
    return VALUE_TYPES.get(t, t)


def _with_article(t: str) -> str:
    noun = _noun(t)
    if t == "Grasp":
        return "one grasp (Grasp)"
    return ("an " if noun[:1] in "aeiou" else "a ") + f"{noun} ({t})"


def _needs(accepts: tuple[str, ...]) -> str:
    return " or ".join(_with_article(t) for t in accepts)


def _initial_kind(value: Any) -> str | None:
    """What a value from the task's ``blackboard:`` clearly is, when no skill could take it as one
    of the declared types (a number, text, ...); None for a mapping (not judged)."""
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "a list"
    return None


def _initial_fits(value: Any, accepts: tuple[str, ...]) -> bool:
    if value is None or isinstance(value, dict):  # null: a placeholder that code fills in before the read
        return True
    if isinstance(value, list):
        return any(t.startswith("list[") for t in accepts) and all(isinstance(v, dict) for v in value)
    return False


def _producers(registry: Registry | None, accepts: tuple[str, ...], have: str | None = None) -> list[str]:
    """'kind's `field` key' for every node kind whose write field produces one of ``accepts``; the
    kinds that read a value of type ``have`` (what the key holds now) first."""
    if registry is None:
        return []
    out = []
    for kind in registry.kinds():
        model = registry.get(kind).spec
        fields, types = model.bb_fields(), model.bb_types()
        reads_have = any(a == "read" and have in types.get(f, ()) for f, a in fields.items())
        for f, a in fields.items():
            if a == "write" and types.get(f, ("any",))[0] in accepts:
                out.append((not reads_have, f"{kind}'s `{f}` key"))
    return [text for _, text in sorted(out)]


def _type_mismatch(node: NodeSpec, fname: str, key: str, accepts: tuple[str, ...],
                   writers: list[tuple[NodeSpec, str, str]], initial: dict[str, Any],
                   registry: Registry | None) -> str | None:
    """The message for a read of ``key`` whose writers produce a type the reader does not accept."""
    shown = _show_key(node, fname, key)
    reader = f"{node.kind}.{fname} needs {_needs(accepts)}"
    def fix(have: str | None) -> str:
        makers = _producers(registry, accepts, have)
        return f": use {' or '.join(makers)}" if makers else ""

    for w, wf, t in writers:
        if (t == "any" and w.kind == "set_value" and all(a in VALUE_TYPES for a in accepts)
                and not _initial_fits(getattr(w, "value", None), accepts)):
            # set_value writes whatever its literal is: judged as a value under 'blackboard:' is (a
            # reader of a plugin's own type is not judged: its values are unknown here).
            lit = w.value
            what = _initial_kind(lit) or type(lit).__name__
            return (f"{shown} is set to {_short(lit)} ({what}) by {w.path}; {reader}{fix(None)} "
                    "instead of set_value")
        if t == "any" or t in accepts:
            continue
        hint = fix(t)
        if t == "list[Grasp]" and "Grasp" in accepts:
            ref = getattr(w, wf, None) or f"{{{key}}}"
            hint = (f": use approach's `chosen` key (approach: {{grasp: \"{ref}\", chosen: \"{{grasp}}\"}}, "
                    f"then read \"{{grasp}}\")")
        return f"{shown} is {w.kind}'s {_noun(t)} ({t}, written by {w.path}.{wf}); {reader}{hint}"
    if key in initial and not _initial_fits(initial[key], accepts):
        what = _initial_kind(initial[key]) or type(initial[key]).__name__
        return (f"the task's blackboard sets {shown} to {_short(initial[key])} ({what}); {reader}{fix(None)} "
                "instead of a value under 'blackboard:'")
    return None


def _local_to_a_use(name: str, scope: str, writers: dict[str, list[tuple[NodeSpec, str, str]]],
                    uses: dict[str, "SubtreeUseSpec"]) -> str:
    """For a read of key ``name`` (in ``scope``) that nothing wrote: when an earlier subtree use
    wrote a key of that name, local to the use, how to pass it out; else ''. A use whose key
    parameter defaults to the key is preferred (giving that argument is the whole fix), then the
    latest use."""
    found = []
    for k, ws in writers.items():
        rest = k[len(scope):]
        if not k.startswith(scope) or not rest.endswith("/" + name):
            continue
        use = uses.get(scope + rest.split("/", 1)[0] + "/")
        if use is None:
            continue
        w, wf, _ = ws[0]
        o = None
        if w._loc is not None and not isinstance(w, Broken):
            o, _ = w._loc[0].origin(tuple(w._loc[1]) + (wf,))
        by_default = o is not None and o.how == "default" and o.scope == use._scope
        found.append((by_default, use.path, use, o))
    if not found:
        return ""
    by_default, _, use, o = next((f for f in reversed(found) if f[0]), found[-1])
    where = f"; '{{{name}}}' is written inside the subtree use {use.path} ({use.subtree}), where keys are local"
    if by_default:
        return f"{where} (the default of its key parameter '{o.param}'); give the use {o.param}: \"{{{name}}}\""
    return (f"{where}; pass it out with a key parameter (params: {{{name}: {{type: key}}}}, and ${name} for "
            f"\"{{{name}}}\" in its tree) and give the use {name}: \"{{{name}}}\"")


def check_blackboard(tree: NodeSpec, initial: set[str] | dict[str, Any],
                     registry: Registry | None = None) -> list[Diagnostic]:
    """Every key a node reads must be written by an earlier node (depth-first, tick order), and
    hold a value of a type the reader accepts (see :class:`bt_manip.spec.base.BB`)."""
    out = []
    values = dict(initial) if isinstance(initial, dict) else {}
    written = set(initial)
    writers: dict[str, list[tuple[NodeSpec, str, str]]] = {}
    uses: dict[str, SubtreeUseSpec] = {}  # key scope -> the subtree use it is local to
    for node in tree.walk():
        if isinstance(node, SubtreeUseSpec):
            uses[node._scope] = node
        types = {} if isinstance(node, Broken) else node.bb_types()
        for fname, key in node.bb_reads().items():
            if key not in written:
                scope = key.rsplit("/", 1)[0] + "/" if "/" in key else ""
                local = [k[len(scope):] for k in written if k.startswith(scope) and "/" not in k[len(scope):]]
                hint = (_local_to_a_use(key[len(scope):], scope, writers, uses)
                        or did_you_mean(f"{{{key[len(scope):]}}}", [f"{{{k}}}" for k in local]))
                out.append(_field_diag(node, fname, f"reads blackboard key {_show_key(node, fname, key)} that no "
                                                    f"earlier node writes{hint}"))
                continue
            accepts = types.get(fname, ("any",))
            if "any" in accepts:
                continue
            message = _type_mismatch(node, fname, key, accepts, writers.get(key, []), values, registry)
            if message:
                out.append(_field_diag(node, fname, message))
        for fname, key in node.bb_writes().items():
            written.add(key)
            t = types.get(fname, ("any",))[0]
            if node.kind == "for_each" and fname == "item":
                # The item is one element of the list: list[Grasp] -> Grasp, when every writer of
                # the list says what it holds.
                listed = [w[2] for w in writers.get(node.bb_reads().get("items"), [])]
                inner = {x[5:-1] for x in listed if x.startswith("list[") and x.endswith("]")}
                if listed and len(inner) == 1 and len(listed) == sum(x.startswith("list[") for x in listed):
                    t = inner.pop()
            writers.setdefault(key, []).append((node, fname, t))
    return out


def _writers(tree: NodeSpec) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for node in tree.walk():
        for key in node.bb_writes().values():
            out.setdefault(key, []).append(node.kind)
    return out


def _literals(tree: NodeSpec) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for node in tree.walk():
        if node.kind == "set_value" and not isinstance(node, Broken):
            out.setdefault(node.bb_writes()["key"], []).append(node.value)
    return out


def _task_reasons(tree: NodeSpec, registry: Registry) -> set[str]:
    from ..catalog import known_reasons

    out = known_reasons(registry)
    for node in tree.walk():
        r = getattr(node, "reason", None)
        if isinstance(r, str):
            out.add(r)
    return out


# -- entry points ------------------------------------------------------------------------------------
def _header(data: dict, doc: Doc, errors: list[Diagnostic]) -> TaskHeader:
    """The header, validated; on errors, the valid parts (defaults for the rest) so checks go on."""
    try:
        return TaskHeader.model_validate(data)
    except pydantic.ValidationError as exc:
        errors.extend(diagnostics_from(exc, data, doc, (), TaskHeader))
        bad = {e["loc"][0] for e in exc.errors() if e["loc"]}
        good = {k: v for k, v in data.items() if k in TaskHeader.model_fields and k not in bad}
        return TaskHeader.model_construct(**good)


def _registry_for(registry: Registry | None) -> Registry:
    if registry is not None:
        return registry.copy()
    from ..plugins import base_registry

    return base_registry()


def load_task(path: str | Path, registry: Registry | None = None, *, scene: str | Path | None = None,
              trust_plugins: bool = True) -> TaskSpec:
    """Load and validate a task file. Raises :class:`TaskError` listing every problem found.

    ``registry`` defaults to the built-in kinds plus installed entry-point plugins; the task's own
    plugin files are added to a copy of it. ``scene`` is a scene file the task will run on instead
    of its own (``--scene``): the task's object references and success criteria are checked
    against that scene. Without ``trust_plugins`` the task's plugin files are read without running
    them (:mod:`bt_manip.spec.plugin_ast`): the task is checked, and cannot be built.
    """
    path = Path(path)
    doc = load(path, collect=True)
    data = doc.data
    errors: list[Diagnostic] = list(doc.errors)  # duplicate keys: reported with everything else
    if not isinstance(data, dict):
        raise TaskError(errors + doc.error((), "the top level of a task file must be a mapping with keys 'task', "
                                               "'tree', ...").diagnostics)
    if "task" not in data and "tree" not in data and "subtrees" in data:
        raise TaskError(errors + doc.error((), "this file holds subtrees but no 'task' and 'tree': it is a library "
                                               "for 'include:', not a task (bt validate checks it as a "
                                               "library)").diagnostics)
    header = _header(data, doc, errors)
    registry = _registry_for(registry)

    from ..plugins import load_task_plugins

    plugins, perrs = load_task_plugins(registry, list(getattr(header, "plugins", []) or []), path,
                                       lambda i: doc.pos(("plugins", i)), trust=trust_plugins)
    errors.extend(perrs)

    lib = Library(files=[str(path)])
    taken = set(registry.kinds())
    collect_includes(doc, data, path, [path], taken, lib, errors, {path.resolve()})
    parse_defs(doc, data, taken, lib, errors)

    safety = SafetySpec()
    if isinstance(data.get("safety", {}), dict):
        try:
            safety = validate(SafetySpec, data.get("safety") or {}, doc, ("safety",))
        except TaskError as exc:
            errors.extend(exc.diagnostics)
    scene_override, scene_path, scene = scene, None, None
    scene_label = getattr(header, "scene", None)
    scene_file = None  # the scene the references are checked against: --scene's, or the task's
    if isinstance(getattr(header, "scene", None), str):
        from .paths import escape_problem

        scene_path = (path.parent / header.scene).resolve()
        escape = escape_problem(scene_path, path, "scene file") if scene_path.exists() else None
        if scene_path.is_dir():
            errors.append(doc.error(("scene",), f"scene {header.scene} ({scene_path}) is a directory, not a "
                                                "scene file").diagnostics[0])
        elif not scene_path.is_file():
            hint = did_you_mean_file(header.scene, scene_path)
            errors.append(doc.error(("scene",), f"scene file not found: {header.scene} (tried {scene_path})"
                                                f"{hint}").diagnostics[0])
        elif escape:
            errors.append(doc.error(("scene",), escape).diagnostics[0])
        elif scene_override is None:
            scene_file = scene_path
    if scene_override is not None:
        scene_label = str(scene_override)
        other = Path(scene_override)
        if other.is_dir():
            errors.append(Diagnostic(None, "--scene", f"{scene_override} is a directory, not a scene file"))
        elif not other.is_file():
            hint = did_you_mean_file(str(scene_override), other.resolve())
            errors.append(Diagnostic(None, "--scene", f"scene file not found: {scene_override} "
                                                      f"(tried {other.resolve()}){hint}"))
        else:
            scene_file = other
    if scene_file is not None:
        from ..plant.scene import load_scene

        try:
            scene = load_scene(scene_file)
        except TaskError as exc:
            errors.extend(exc.diagnostics)

    p = _Parser(registry, lib, errors)
    tree = None
    if "tree" in data:
        root = Src(doc)
        errs: list[Diagnostic] = []
        raw_tree = substitute(data["tree"], ("tree",), None, root, {}, errs, "")
        p.add_all(errs)
        tree = p.node(raw_tree, root, ("tree",), ("tree",))
    success = data.get("success") if isinstance(data.get("success"), list) else []
    criteria = [p.criterion(c, doc, ("success", i)) for i, c in enumerate(success)]
    initial = dict(getattr(header, "blackboard", {}) or {})
    for key in list(initial):
        if not isinstance(key, str) or not _KEY_NAME.match(key):
            errors.append(Diagnostic(doc.key_pos(("blackboard", key)), f"blackboard[{key!r}]",
                                     f"blackboard key {key!r} is not a key name: letters, digits and _, not "
                                     "starting with a digit (e.g. 'cup_pose'); '/' is reserved for the keys "
                                     "of subtree uses"))
            del initial[key]
    if tree is not None:
        p.add_all(check_blackboard(tree, initial, registry))
    objects = ({o.name for o in scene.spec.objects} if scene is not None
               else _Unread() if scene_path is not None or scene_override is not None else None)
    p.add_all(scene_diagnostics(tree, [c for c in criteria if c is not None], scene, scene_label, doc,
                                safety=safety, initial=initial, registry=registry, objects=objects))
    if scene is None and any(c is not None for c in criteria) and scene_path is None and scene_override is None:
        p.add(Diagnostic(doc.key_pos(("success",)), "success",
                         "success criteria are judged on the plant: the task needs a 'scene'"))
    if errors:
        raise TaskError(sort_diagnostics(_one_per_number(errors), lib.files))
    spec = TaskSpec(
        task=header.task, description=header.description, file=str(path),
        scene=str(scene_path) if scene_path else None, safety=safety, tick_hz=header.tick_hz,
        max_sim_time_s=header.max_sim_time_s, blackboard=header.blackboard, tree=tree,
        success=tuple(c for c in criteria if c is not None), plugins=tuple(plugins),
        files=tuple(lib.files), subtrees={n: d.describe() for n, d in lib.subtrees.items()},
    )
    spec._registry = registry
    return spec


def _one_per_number(errors: list[Diagnostic]) -> list[Diagnostic]:
    """The errors without a model's 'must be a finite number' where the YAML reader has reported the
    same value as not finite."""
    reported = {str(d.pos) for d in errors if "is not a finite number" in d.message}
    return [d for d in errors if not (d.message.startswith("must be a finite number") and str(d.pos) in reported)]


def scene_diagnostics(tree: NodeSpec | None, criteria, scene, scene_label: str | None, doc: Doc, *,
                      safety: SafetySpec, initial: dict[str, Any], registry: Registry,
                      objects: set[str] | None = None) -> list[Diagnostic]:
    """The checks of a task against the scene it runs on: every node's ``cross_check`` (the objects
    skills name, ...), the objects the success criteria name, and the handover partner that
    ``handed_over`` needs. :func:`load_task` runs them on the task's scene or ``scene=``'s, and
    :func:`bt_manip.run_task` on a scene given to it (``doc`` is the task file's). ``objects``
    defaults to the scene's object names (None without a scene)."""
    out: list[Diagnostic] = []
    if objects is None and scene is not None:
        objects = {o.name for o in scene.spec.objects}
    if tree is not None:
        check = TaskCheck(safety, objects, scene,
                          initial, _writers(tree), _task_reasons(tree, registry), registry, _literals(tree))
        for node in tree.walk():
            if isinstance(node, Broken):
                continue
            for fname, message in node.cross_check(check):
                out.append(_field_diag(node, fname, message))
    if scene is not None:
        names = {o.name for o in scene.spec.objects}
        for c in criteria:
            out.extend(_criterion_objects(c, names, scene_label, doc))
            base = tuple(_crit_path(c))
            if base[-1] == "handed_over" and scene.spec.handover_partner is None:
                out.append(Diagnostic(doc.pos(base), format_path(base),
                                      f"handed_over is judged on the scene's handover partner, and scene "
                                      f"{scene_label} has none (see sim/table_cup_handover.yaml)"))
    seen: set[tuple[str, str]] = set()  # once each, as _Parser.add records them
    unique = []
    for d in out:
        key = (str(d.pos), _strip_note(d.message))
        if key not in seen:
            seen.add(key)
            unique.append(d)
    return unique


def load_task_library(path: str | Path, *, trust_plugins: bool = True) -> tuple[Registry, dict[str, dict]]:
    """The registry of a task (with its plugins) and its subtrees (:meth:`SubtreeDef.describe`)."""
    spec = load_task(path, trust_plugins=trust_plugins)
    return spec.registry, dict(spec.subtrees)


def sort_diagnostics(diags: list[Diagnostic], files: list[str]) -> list[Diagnostic]:
    """By file (the task first, then includes in reading order), then line and column."""
    order = {f: i for i, f in enumerate(files)}

    def key(d: Diagnostic):
        if d.pos is None:
            return (-1, "", 0, 0)
        return (order.get(d.pos.file, len(order)), d.pos.file, d.pos.line, d.pos.col)

    return sorted(diags, key=key)


#: Fields of a success criterion that name objects of the scene (one name, or a list of names).
CRITERION_OBJECT_FIELDS = ("object", "objects", "container", "support")


def _criterion_objects(c: CriterionUse, names: set[str], scene_label: str | None, doc: Doc) -> list[Diagnostic]:
    """A diagnostic for every object a criterion names that the scene does not have."""
    out = []
    base = tuple(_crit_path(c))
    shown = ", ".join(sorted(names)) or "none"
    for fname in CRITERION_OBJECT_FIELDS:
        value = getattr(c.spec, fname, None)
        items = [((fname,), value)] if isinstance(value, str) else (
            [((fname, i), v) for i, v in enumerate(value)] if isinstance(value, (tuple, list)) else [])
        for sub, obj in items:
            if isinstance(obj, str) and _KEY.match(obj):
                out.append(Diagnostic(doc.pos(base + sub), format_path(base + sub),
                                      f"'{obj}' is a blackboard key; a success criterion names the object "
                                      f"itself (objects: {shown}): criteria are judged on the scene's ground "
                                      "truth when the run is over, from the task file alone, not from what the "
                                      "tree wrote"))
            elif isinstance(obj, str) and obj not in names:
                out.append(Diagnostic(doc.pos(base + sub), format_path(base + sub),
                                      f"no object '{obj}' in scene {scene_label}{did_you_mean(obj, names)}; "
                                      f"objects: {shown}"))
    return out


def _crit_path(c: CriterionUse) -> Path_:
    m = re.match(r"^success\[(\d+)\]\.(\w+)$", c.path)
    return ("success", int(m.group(1)), m.group(2)) if m else ("success",)


@dataclass
class LibrarySpec:
    """A checked library file (what ``include:`` reads)."""

    file: str
    description: str
    subtrees: dict[str, str]  # name -> signature
    files: tuple[str, ...]
    #: name -> :meth:`SubtreeDef.describe` (what ``bt schema`` lists)
    described: dict[str, dict] = field(default_factory=dict)


def load_library(path: str | Path, registry: Registry | None = None) -> LibrarySpec:
    """Check a file meant for ``include:``: its structure, parameters and includes.

    Subtree bodies are checked where a task uses them (parameters are substituted first).
    """
    path = Path(path)
    doc = load(path, collect=True)
    errors: list[Diagnostic] = list(doc.errors)
    if not isinstance(doc.data, dict):
        raise TaskError(errors + doc.error((), "a library file must be a mapping with 'subtrees'").diagnostics)
    header = None
    try:
        header = validate(LibraryHeader, doc.data, doc)
    except TaskError as exc:
        errors.extend(exc.diagnostics)
    registry = _registry_for(registry)
    lib = Library(files=[str(path)])
    taken = set(registry.kinds())
    collect_includes(doc, doc.data, path, [path], taken, lib, errors, {path.resolve()})
    parse_defs(doc, doc.data, taken, lib, errors)
    if errors:
        raise TaskError(errors)
    return LibrarySpec(str(path), header.description if header else "",
                       {n: d.signature() for n, d in lib.subtrees.items()}, tuple(lib.files),
                       {n: d.describe() for n, d in lib.subtrees.items()})


def top_level_keys(path: str | Path) -> set[str]:
    """The top-level keys of a YAML file; empty when it cannot be read or is not a mapping (the
    loaders report why)."""
    from ..yamlpos import top_keys

    return top_keys(path)  # from the YAML events: nothing is built, a huge file is not read twice


def is_library(path: str | Path) -> bool:
    """True for a file meant for ``include:`` (``subtrees`` without ``task`` and ``tree``).

    Any problem reading the file gives False: :func:`load_task` then reports it.
    """
    keys = top_level_keys(path)
    return "subtrees" in keys and not keys & {"task", "tree"}
