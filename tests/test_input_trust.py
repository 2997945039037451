"""What loading may read and run: plugins read without running them, paths kept in the project,
and the scene-file schema."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import jsonschema
import pytest

import bt_manip
from bt_manip.cli.schema_cmd import scene_schema_text, schema_text
from bt_manip.errors import TaskError
from bt_manip.spec.loader import load_task
from bt_manip.yamlpos import load

from .conftest import ROOT, SIM

#: A plugin that leaves a file behind when it is imported (its code ran).
PLUGIN = '''\
from pathlib import Path
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import Field

from bt_manip import NodeSpec
from bt_manip.spec.base import BBWrite

Path(__file__).with_name("IMPORTED").write_text("the plugin ran")
LIMIT = 2.5


class MarkSpec(NodeSpec):
    """Write a number."""

    level: float = Field(1.0, ge=0.0, le=LIMIT, description="A level.")
    mode: str = Field("a", description="A mode.")
    out: BBWrite = Field("{mark}", description="Where to write.")


class Mark(Behaviour):
    def __init__(self, spec, ctx):
        super().__init__(spec.name or "mark")
        self.spec, self.ctx = spec, ctx

    def update(self):
        self.ctx.blackboard.set(self.spec.out[1:-1], self.spec.level)
        return Status.SUCCESS


def register(registry):
    registry.register("mark", MarkSpec, Mark)
'''


def _project(tmp_path: Path, tree: str) -> Path:
    (tmp_path / "pyproject.toml").touch()
    (tmp_path / "plugins").mkdir(exist_ok=True)
    (tmp_path / "plugins" / "mark.py").write_text(PLUGIN)
    (tmp_path / "tasks").mkdir(exist_ok=True)
    task = tmp_path / "tasks" / "t.yaml"
    task.write_text(f"task: t\nplugins: [../plugins/mark.py]\ntree:\n{textwrap.indent(textwrap.dedent(tree), '  ')}")
    return task


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "bt_manip", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_validate_and_schema_do_not_run_plugin_code(tmp_path):
    task = _project(tmp_path, "sequence:\n  - mark: {level: 2.0, out: '{m}'}\n  - check: {key: '{m}', op: ge, value: 1}\n")
    marker = tmp_path / "plugins" / "IMPORTED"
    r = _cli("validate", str(task))
    assert r.returncode == 0, r.stderr
    assert "plugin nodes mark checked from the plugin's source without running it" in r.stdout
    r = _cli("schema", "--task", str(task))
    assert r.returncode == 0, r.stderr
    assert "mark" in json.loads(r.stdout)["$defs"]["node"]["anyOf"][1]["properties"]
    assert not marker.exists()
    r = _cli("validate", "--trust-plugins", str(task))
    assert r.returncode == 0, r.stderr
    assert marker.read_text() == "the plugin ran"


@pytest.mark.parametrize("body, message", [
    ("mark: {levle: 1.0}", "tree.mark.levle: unknown key 'levle' (did you mean 'level'?)"),
    ("mark: {level: 9.0}", "tree.mark.level: must be <= 2.5 (got 9.0)"),
    ("mark: {level: .nan}", "tree.mark.level: .nan is not a finite number"),
    ("mark: {mode: [1, 2]}", "tree.mark.mode: expected a string"),
    ("mark: {out: 'm'}", 'tree.mark.out: a blackboard key is written in braces and quotes: "{m}"'),
    ("sequence: [mark, {check: {key: '{nowhere}', op: ge, value: 1}}]",
     "reads blackboard key '{nowhere}' that no earlier node writes"),
], ids=["misspelt", "range", "nan", "type", "key", "unwritten key"])
def test_plugin_nodes_are_checked_without_running_the_plugin(tmp_path, body, message):
    task = _project(tmp_path, body + "\n")
    with pytest.raises(TaskError) as ei:
        load_task(task, trust_plugins=False)
    assert message in str(ei.value)
    assert not (tmp_path / "plugins" / "IMPORTED").exists()


def test_a_plugin_outside_the_project_is_refused_unless_allowed(tmp_path):
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "mark.py").write_text(PLUGIN)
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "pyproject.toml").touch()
    task = proj / "t.yaml"
    task.write_text("task: t\nplugins: [../elsewhere/mark.py]\ntree: mark\n")
    r = _cli("validate", str(task))
    assert r.returncode == 2
    assert (f"{task}:2:11: plugins[0]: plugin file {other / 'mark.py'} is outside the allowed directories"
            in r.stderr)
    r = _cli("validate", "--allow-path", str(other), str(task))
    assert r.returncode == 0, r.stderr
    assert not (other / "IMPORTED").exists()


def test_includes_and_scenes_outside_the_project_are_refused_unless_allowed(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    (shared / "lib.yaml").write_text("subtrees:\n  up:\n    tree: success\n")
    (shared / "scene.yaml").write_text((SIM / "table_cup.yaml").read_text())
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / ".git").mkdir()
    task = proj / "t.yaml"
    task.write_text("task: t\nscene: ../shared/scene.yaml\ninclude: [../shared/lib.yaml]\ntree: up\n")
    monkeypatch.chdir(proj)
    with pytest.raises(TaskError) as ei:
        load_task(task)
    msgs = [str(d) for d in ei.value.diagnostics]
    assert msgs[0].startswith(f"{task}:2:8: scene: scene file {shared / 'scene.yaml'} is outside the allowed")
    assert msgs[1].startswith(f"{task}:3:11: include[0]: include file {shared / 'lib.yaml'} is outside the allowed")
    monkeypatch.setenv("BT_MANIP_ALLOW_PATHS", str(shared))
    assert load_task(task).task == "t"


def test_a_symlink_out_of_the_project_is_outside(tmp_path, monkeypatch):
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "pyproject.toml").touch()
    (tmp_path / "lib.yaml").write_text("subtrees:\n  up:\n    tree: success\n")
    (proj / "lib.yaml").symlink_to(tmp_path / "lib.yaml")
    task = proj / "t.yaml"
    task.write_text("task: t\ninclude: [lib.yaml]\ntree: up\n")
    monkeypatch.chdir(proj)
    with pytest.raises(TaskError, match="is outside the allowed directories"):
        load_task(task)


# -- the scene-file schema ---------------------------------------------------------------------------------
def test_committed_scene_schema_is_the_generated_one():
    assert (ROOT / "scene.schema.json").read_text() == scene_schema_text(), \
        "scene.schema.json is stale: run 'bt schema --scene -o scene.schema.json'"


def test_every_shipped_scene_satisfies_the_scene_schema():
    v = jsonschema.Draft202012Validator(json.loads((ROOT / "scene.schema.json").read_text()))
    files = sorted(SIM.glob("*.yaml"))
    assert len(files) >= 10
    for f in files:
        errors = list(v.iter_errors(load(f).data))
        assert not errors, f"{f}: {errors[0].message} at {list(errors[0].absolute_path)}"


@pytest.mark.parametrize("change, where", [
    (lambda d: d["objects"][0].update(shape="cylindre"), ["objects", 0]),
    (lambda d: d["objects"][0].update(radius=0.03), ["objects", 0]),
    (lambda d: d.update(camra={}), []),
    (lambda d: d.setdefault("physics", {}).update(time_step_s=1e-300), ["physics", "time_step_s"]),
    (lambda d: d.setdefault("table", {}).update(size_m=[-1.0, 1.0]), ["table", "size_m", 0]),
    (lambda d: d["objects"][0].update(color_rgba=[2.0, 0, 0, 1]), ["objects", 0]),
], ids=["misspelt shape", "misspelt field", "misspelt section", "time step", "table size", "colour"])
def test_scene_schema_rejects_what_editors_should_flag(change, where):
    v = jsonschema.Draft202012Validator(json.loads(scene_schema_text()))
    data = load(SIM / "table_cup.yaml").data
    change(data)
    err = jsonschema.exceptions.best_match(v.iter_errors(data))
    assert err is not None
    assert list(err.absolute_path)[: len(where)] == where


def test_every_scene_section_has_descriptions():
    schema = json.loads(scene_schema_text())
    for name, d in schema["$defs"].items():
        for fname, prop in d.get("properties", {}).items():
            assert prop.get("description"), f"{name}.{fname} has no description"


def test_task_schema_from_a_directory_knows_its_subtrees_and_plugins(tmp_path):
    task = _project(tmp_path, "mark\n")
    (tmp_path / "tasks" / "lib.yaml").write_text("subtrees:\n  twice:\n    params: {n: int}\n    tree: success\n")
    schema = json.loads(schema_text([str(tmp_path / "tasks")]))
    v = jsonschema.Draft202012Validator(schema)
    assert v.is_valid({"task": "x", "tree": {"sequence": [{"twice": {"n": 2}}, {"mark": {"level": 1.0}}]}})
    assert not v.is_valid({"task": "x", "tree": {"twise": {"n": 2}}})
    assert not v.is_valid({"task": "x", "tree": {"twice": {}}})  # n is required
    assert not v.is_valid({"task": "x", "tree": {"mark": {"level": 9.0}}})
    assert not (tmp_path / "plugins" / "IMPORTED").exists()
    assert bt_manip.load_task(task).task == "t"  # bt run's loading imports it
    assert (tmp_path / "plugins" / "IMPORTED").exists()


def test_a_kind_registered_in_a_loop_needs_trust_and_says_so(tmp_path):
    (tmp_path / "pyproject.toml").touch()
    (tmp_path / "p.py").write_text(textwrap.dedent('''\
        from py_trees.behaviours import Success
        from bt_manip import NodeSpec

        class S(NodeSpec):
            """Nothing."""

        def register(registry):
            for kind in ["dyn_a"]:
                registry.register(kind, S, lambda spec, ctx: Success(name=kind))
        '''))
    task = tmp_path / "t.yaml"
    task.write_text("task: t\nplugins: [p.py]\ntree: dyn_a\n")
    r = _cli("validate", str(task))
    assert r.returncode == 2
    assert ("unknown node kind 'dyn_a'; the plugins p.py were read without running them and register no such "
            "kind in a form that can be read from their source: --trust-plugins imports them") in r.stderr
    r = _cli("validate", "--trust-plugins", str(task))
    assert r.returncode == 0, r.stderr


def test_task_schema_names_the_kinds_a_misspelt_criterion_could_be():
    v = jsonschema.Draft202012Validator(json.loads((ROOT / "task.schema.json").read_text()))
    err = jsonschema.exceptions.best_match(v.iter_errors(
        {"task": "t", "tree": "success", "success": [{"object_lifed": {"object": "cup"}}]}))
    assert err.message.startswith("'object_lifed' is not one of [") and "'object_lifted'" in err.message
    node = json.loads((ROOT / "task.schema.json").read_text())["$defs"]["node"]["anyOf"][1]
    assert "lift" in node["propertyNames"]["enum"] and "pick" in node["propertyNames"]["enum"]
    assert node["properties"]["lift"]["markdownDescription"].startswith("**lift** (leaf): ")


def test_a_plugin_node_whose_fields_cannot_be_read_is_reported_unchecked(tmp_path):
    (tmp_path / "pyproject.toml").touch()
    (tmp_path / "base.py").write_text("from bt_manip import NodeSpec\n\nclass Base(NodeSpec):\n    x: float = 1.0\n")
    (tmp_path / "p.py").write_text(textwrap.dedent('''\
        from py_trees.behaviours import Success
        from base import Base

        class S(Base):
            """Inherits fields from another module."""

        def register(registry):
            registry.register("opaque", S, lambda spec, ctx: Success(name="o"))
        '''))
    task = tmp_path / "t.yaml"
    task.write_text("task: t\nplugins: [p.py]\ntree: {opaque: {x: 2.0}}\n")
    r = _cli("validate", str(task))
    assert r.returncode == 0, r.stderr
    assert "the fields of plugin nodes opaque were NOT checked" in r.stdout


def test_a_subtree_defined_twice_differently_is_accepted_loosely(tmp_path):
    d = tmp_path / "tasks"
    d.mkdir()
    (d / "a.yaml").write_text("subtrees:\n  go:\n    params: {n: int}\n    tree: success\n")
    (d / "b.yaml").write_text("subtrees:\n  go:\n    params: {x: float}\n    tree: success\n")
    v = jsonschema.Draft202012Validator(json.loads(schema_text([str(d)])))
    assert v.is_valid({"task": "t", "tree": {"go": {"n": 1}}}) and v.is_valid({"task": "t", "tree": {"go": {"x": 1.0}}})
    assert not v.is_valid({"task": "t", "tree": {"goo": {"n": 1}}})
