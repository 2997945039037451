"""The import graph of bt_manip: no circles between modules, and no module importing from a layer above
its own.

The graph is read from the source (``ast``), not by importing: every ``import`` and ``from ... import``
of every module under ``bt_manip/``, at module level and inside functions alike (a function-level
import is still a dependency; it only runs later). One kind of import is left out, by rule: those
under ``if TYPE_CHECKING:``. They never run, and they are how a lower module names a type from above
in an annotation (``context.RunContext.monitor: SafetyMonitor``).

A module's layer is that of the longest entry of :data:`LAYERS` that is its name or a package
holding it. A module may import from its own layer and the layers below; the circle check keeps the
imports inside one layer in order.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "bt_manip"

#: Lowest first. Each entry: a module, or a package standing for all its modules not named elsewhere.
LAYERS: list[tuple[str, ...]] = [
    # values and helpers that know nothing of trees or the simulator
    ("errors", "yamlpos", "types", "plant.geometry", "spec.base", "spec.paths", "spec.source"),
    # the task language: node and criterion tables, the data-flow checks, task and safety settings
    ("registry", "catalog", "criteria", "spec.validate", "spec.plugin_ast", "spec.task", "spec.subtrees",
     "safety.limits", "safety.operator"),
    ("plant",),
    ("perception", "grasping"),
    # what every node is given at construction
    ("context",),
    ("safety",),
    ("skills", "conditions", "control"),
    ("builtin",),
    # from a task file to a tree; the logs and views a run writes
    ("builder", "plugins", "spec", "schema", "scene_docs", "views", "log"),
    ("runner",),
    ("eval",),
    ("cli", "__main__", ""),  # "" is the package itself (bt_manip/__init__.py)
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        parts = path.relative_to(PKG).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _type_checking_only(tree: ast.Module) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return skip


def _known(name: str) -> str | None:
    """The bt_manip module (relative name) that an absolute dotted name refers to, if any."""
    if name != "bt_manip" and not name.startswith("bt_manip."):
        return None
    rel = name[len("bt_manip."):] if name != "bt_manip" else ""
    while rel not in MODULES:
        rel = rel.rpartition(".")[0]
    return rel


def imports_of(module: str) -> set[str]:
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    skip = _type_checking_only(tree)
    package = f"bt_manip.{module}".rstrip(".") if path.name == "__init__.py" else f"bt_manip.{module}".rpartition(".")[0]
    names: list[str] = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            # ``from . import gripper`` imports a module; ``from .x import name`` a name of module x
            names += [f"{source}.{a.name}" if f"{source}.{a.name}"[len("bt_manip."):] in MODULES else source
                      for a in node.names]
    found = {_known(n) for n in names}
    return {m for m in found if m is not None and m != module}


GRAPH = {m: imports_of(m) for m in MODULES}


def layer_of(module: str) -> int | None:
    best, level = -1, None
    for i, entries in enumerate(LAYERS):
        for entry in entries:
            if (entry == "" or module == entry or module.startswith(entry + ".")) and len(entry) > best:
                best, level = len(entry), i
    return level


def test_the_walker_sees_the_imports_it_should():
    """A check on the check: known edges of each kind are found (relative, ``from . import``,
    function-level) and a TYPE_CHECKING-only one is not."""
    assert {"context", "builtin", "registry", "safety.decorator"} <= GRAPH["builder"]
    assert "grasping.gripper" in GRAPH["grasping.cloud"]  # from . import gripper
    assert "grasping.cloud" in GRAPH["grasping.candidates"]  # inside candidates()
    assert "builtin" in GRAPH["plugins"]  # inside base_registry()
    assert "safety.monitor" not in GRAPH["context"]  # under TYPE_CHECKING
    assert len(MODULES) > 100


def test_every_module_has_a_layer():
    assert [m for m in MODULES if layer_of(m) is None] == []


def test_no_module_imports_from_a_layer_above_its_own():
    upward = sorted(f"{m} (layer {layer_of(m)}) imports {d} (layer {layer_of(d)})"
                    for m, deps in GRAPH.items() for d in deps if layer_of(d) > layer_of(m))
    assert upward == []


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_there_is_no_import_circle():
    assert _cycles(GRAPH) == []


@pytest.mark.parametrize("module, forbidden", [
    ("registry", {"builtin"}), ("log.recorder", {"runner"}), ("eval", {"cli", "cli.common"}),
    ("skills.base", {"builder"}), ("safety.decorator", {"builder"}), ("control.composites", {"builder"}),
    ("grasping.candidates", {"skills", "skills.base"}), ("perception.detector", {"skills", "skills.base"}),
])
def test_the_imports_that_ran_back_up_stay_gone(module, forbidden):
    """The registry does not import the built-in kinds, the recorder not the runner, the evaluation
    not the command line, the nodes not the builder, perception and grasping not the skills."""
    assert not GRAPH[module] & forbidden
