"""Task file -> :class:`TaskSpec`: positions kept, every mistake reported before the first tick.

Node syntax (every node is a one-key mapping ``{kind: body}``):

* leaf:      ``close_gripper: {max_force_n: 20}`` (an empty body may be ``{}``, nothing, or the
  bare kind as a list item: ``- open_gripper``);
* composite: ``sequence: [child, child]`` or ``sequence: {memory: false, children: [...]}``;
* decorator: ``retry: {attempts: 3, child: {approach: {...}}}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pydantic

from ..errors import Diagnostic, TaskError, did_you_mean, format_path
from ..registry import Registry, default_registry
from ..safety.limits import SafetySpec
from ..yamlpos import Doc, Path_, load
from .base import NodeSpec
from .task import CriterionUse, TaskHeader, TaskSpec
from .validate import diagnostics_from, validate


@dataclass
class TaskCheck:
    """What cross-checks may look at: the safety limits and the scene's object names."""

    safety: SafetySpec
    scene_objects: set[str] | None  # None when the task has no scene
    scene: Any = None


@dataclass
class _Parser:
    doc: Doc
    registry: Registry
    errors: list[Diagnostic] = field(default_factory=list)

    def fail(self, exc: TaskError) -> None:
        self.errors.extend(exc.diagnostics)

    def node(self, data: Any, path: Path_) -> NodeSpec | None:
        doc = self.doc
        if isinstance(data, str):
            kind, body, body_path = data, None, path + (data,)
            kind_pos = doc.pos(path)
        elif isinstance(data, dict):
            if len(data) != 1:
                keys = ", ".join(map(str, data)) or "nothing"
                self.fail(doc.error(path, f"a node is a mapping with exactly one key, its kind (found: {keys})"))
                return None
            kind, body = next(iter(data.items()))
            body_path = path + (kind,)
            kind_pos = doc.key_pos(body_path)
        else:
            self.fail(doc.error(path, f"expected a node such as 'sequence: [...]' (got {type(data).__name__})"))
            return None
        nt = self.registry.get(kind)
        if nt is None:
            hint = did_you_mean(kind, self.registry.kinds())
            self.fail(TaskError.at(kind_pos, format_path(body_path), f"unknown node kind '{kind}'{hint}"))
            return None
        model = nt.spec
        cat = nt.category
        if body is None:
            body = {}
        if cat == "composite" and isinstance(body, list):
            body = {"children": body}
            list_form = True
        else:
            list_form = False
        if not isinstance(body, dict):
            what = "a list of children or a mapping" if cat == "composite" else "a mapping of its fields"
            self.fail(doc.error(body_path, f"'{kind}' takes {what} (got {body!r})"))
            return None
        values = dict(body)
        ok = True
        if cat == "composite" and "children" in values:
            kids = values["children"]
            if not isinstance(kids, list):
                self.fail(doc.error(body_path + ("children",), "children must be a list of nodes"))
                return None
            base = body_path if list_form else body_path + ("children",)
            parsed = [self.node(c, base + (i,)) for i, c in enumerate(kids)]
            ok = all(p is not None for p in parsed)
            values["children"] = tuple(p for p in parsed if p is not None)
            if not kids:
                self.fail(doc.error(base, f"'{kind}' needs at least one child"))
                return None
        if cat == "decorator" and "child" in values:
            child = self.node(values["child"], body_path + ("child",))
            ok = ok and child is not None
            values["child"] = child
        if not ok:
            return None
        try:
            spec = model.model_validate(values)
        except pydantic.ValidationError as exc:
            raw = dict(body)
            if list_form:
                raw = {"children": body["children"]}
            diags = diagnostics_from(exc, raw, doc, body_path, model)
            if list_form:  # positions of list-form children have no 'children' segment
                diags = [Diagnostic(d.pos, d.path.replace(f"{kind}.children", kind), d.message) for d in diags]
            self.errors.extend(diags)
            return None
        return spec.placed(kind, kind_pos, format_path(body_path))

    def criterion(self, data: Any, path: Path_) -> CriterionUse | None:
        doc = self.doc
        if not isinstance(data, dict) or len(data) != 1:
            self.fail(doc.error(path, "a success criterion is a one-key mapping such as "
                                      "'object_lifted: {object: cup, min_height_m: 0.1}'"))
            return None
        kind, body = next(iter(data.items()))
        ct = self.registry.criterion(kind)
        if ct is None:
            hint = did_you_mean(kind, [c.kind for c in self.registry.criteria()])
            self.fail(TaskError.at(doc.key_pos(path + (kind,)), format_path(path + (kind,)),
                                   f"unknown success criterion '{kind}'{hint}"))
            return None
        try:
            spec = validate(ct.spec, body if body is not None else {}, doc, path + (kind,))
        except TaskError as exc:
            self.fail(exc)
            return None
        return CriterionUse(kind=kind, spec=spec, src=doc.key_pos(path + (kind,)), path=format_path(path + (kind,)))


def _check_blackboard(tree: NodeSpec, initial: set[str], doc: Doc, errors: list[Diagnostic]) -> None:
    """Every key a node reads must be written by an earlier node (depth-first, tick order)."""
    written = set(initial)
    for node in tree.walk():
        for fname, key in node.bb_reads().items():
            if key not in written:
                hint = did_you_mean(key, written)
                errors.append(Diagnostic(node.src, f"{node.path}.{fname}",
                                         f"reads blackboard key '{{{key}}}' that no earlier node writes{hint}"))
        written.update(node.bb_writes().values())


def load_task(path: str | Path, registry: Registry | None = None) -> TaskSpec:
    """Load and validate a task file. Raises :class:`TaskError` listing every problem found."""
    path = Path(path)
    registry = registry or default_registry()
    doc = load(path)
    data = doc.data
    if not isinstance(data, dict):
        raise doc.error((), "the top level of a task file must be a mapping with keys 'task', 'tree', ...")
    header = validate(TaskHeader, data, doc)
    p = _Parser(doc, registry)
    safety = SafetySpec()
    try:
        safety = validate(SafetySpec, header.safety, doc, ("safety",))
    except TaskError as exc:
        p.fail(exc)
    scene_path = None
    scene = None
    if header.scene is not None:
        scene_path = (path.parent / header.scene).resolve()
        if not scene_path.exists():
            p.fail(doc.error(("scene",), f"scene file not found: {header.scene} (tried {scene_path})"))
        else:
            from ..plant.scene import load_scene

            try:
                scene = load_scene(scene_path)
            except TaskError as exc:
                p.fail(exc)
    tree = p.node(header.tree, ("tree",))
    criteria = [p.criterion(c, ("success", i)) for i, c in enumerate(header.success)]
    if tree is not None:
        _check_blackboard(tree, set(header.blackboard), doc, p.errors)
        check = TaskCheck(safety, {o.name for o in scene.spec.objects} if scene else None, scene)
        for node in tree.walk():
            for fname, message in node.cross_check(check):
                p.errors.append(Diagnostic(node.src, f"{node.path}.{fname}", message))
    if scene is not None:
        names = {o.name for o in scene.spec.objects}
        for c in criteria:
            obj = getattr(c.spec, "object", None) if c else None
            if isinstance(obj, str) and obj not in names:
                p.errors.append(Diagnostic(c.src, f"{c.path}.object",
                                           f"no object '{obj}' in scene {header.scene}{did_you_mean(obj, names)}"))
    elif any(c is not None for c in criteria):
        p.errors.append(Diagnostic(doc.key_pos(("success",)), "success",
                                   "success criteria are judged on the plant: the task needs a 'scene'"))
    if p.errors:
        raise TaskError(p.errors)
    spec = TaskSpec(
        task=header.task, description=header.description, file=str(path),
        scene=str(scene_path) if scene_path else None, safety=safety, tick_hz=header.tick_hz,
        max_sim_time_s=header.max_sim_time_s, blackboard=header.blackboard, tree=tree,
        success=tuple(c for c in criteria if c is not None),
    )
    spec._registry = registry
    return spec
