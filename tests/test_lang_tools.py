"""Editor and discovery tools: bt schema (committed file), bt skills, bt show (ascii/dot/json/png)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import jsonschema
import pytest

import bt_manip
from bt_manip.cli.schema_cmd import schema_text
from bt_manip.plugins import base_registry
from bt_manip.yamlpos import load

from .conftest import ROOT, TASKS, run_cli

SCHEMA_LINE = "# yaml-language-server: $schema="


def test_committed_schema_is_the_generated_one():
    committed = (ROOT / "task.schema.json").read_text()
    assert committed == schema_text([str(TASKS)]), \
        "task.schema.json is stale: run 'bt schema --task tasks -o task.schema.json'"


def test_every_task_file_points_at_the_schema():
    files = sorted(TASKS.rglob("*.yaml"))
    assert len(files) >= 7
    for f in files:
        first = f.read_text().splitlines()[0]
        rel = os.path.relpath(ROOT / "task.schema.json", f.parent)
        assert first == f"{SCHEMA_LINE}{rel}", f"{f}: first line must be '{SCHEMA_LINE}{rel}'"


def test_task_files_satisfy_the_schema():
    schema = json.loads((ROOT / "task.schema.json").read_text())
    validator = jsonschema.Draft202012Validator(schema)
    for f in sorted(TASKS.rglob("*.yaml")):
        errors = list(validator.iter_errors(load(f).data))
        assert not errors, f"{f}: {errors[0].message} at {list(errors[0].absolute_path)}"


def test_schema_catches_what_editors_should_flag():
    v = jsonschema.Draft202012Validator(json.loads(schema_text()))
    ok = {"task": "t", "tree": {"sequence": [{"lift": {"height_m": 0.1}}, "open_gripper"]}}
    assert v.is_valid(ok)
    assert not v.is_valid({"task": "t", "tree": {"lift": {"height_m": "high"}}})
    assert not v.is_valid({"task": "t", "tree": {"lift": {"hieght_m": 0.1}}})
    assert not v.is_valid({"task": "t", "tree": "success", "safety": {"max_force_n": 80}})  # loosening
    assert not v.is_valid({"task": "t", "tree": "success", "tick": 3})
    # a parameter reference is fine inside a subtree body, not in the task's tree
    body = {"lift": {"height_m": "$h"}}
    assert v.is_valid({"task": "t", "subtrees": {"up": {"params": {"h": "float"}, "tree": body}}, "tree": "success"})
    assert not v.is_valid({"task": "t", "tree": body})
    assert v.is_valid({"subtrees": {"up": {"tree": "success"}}})  # a library file
    # a misspelt kind is refused (as a leaf string, a node key, and inside a subtree body); a
    # subtree use is valid only in a schema made with its definition
    assert not v.is_valid({"task": "t", "tree": "sucess"})
    assert not v.is_valid({"task": "t", "tree": {"sequence": [{"lfit": {"height_m": 0.1}}]}})
    assert not v.is_valid({"subtrees": {"up": {"tree": {"lfit": None}}}})
    assert not v.is_valid({"task": "t", "tree": {"pick": {"object": "cup"}}})
    committed = jsonschema.Draft202012Validator(json.loads((ROOT / "task.schema.json").read_text()))
    assert committed.is_valid({"task": "t", "tree": {"pick": {"object": "cup"}}})
    assert not committed.is_valid({"task": "t", "tree": {"pik": {"object": "cup"}}})
    err = jsonschema.exceptions.best_match(committed.iter_errors({"task": "t", "tree": {"sequence": [{"lfit": {}}]}}))
    assert "'lfit' was unexpected" in err.message and list(err.absolute_path) == ["tree", "sequence", 0]


def test_schema_with_task_lists_its_plugins_and_subtrees():
    schema = json.loads(schema_text(str(TASKS / "lift_cups_and_wipe.yaml")))
    names = list(schema["$defs"]["node"]["anyOf"][1]["properties"])
    assert "wipe" in names and "pick" in names and "put_back" in names
    v = jsonschema.Draft202012Validator(schema)
    assert v.is_valid({"task": "t", "tree": {"pick": {"object": "cup_a"}}})
    assert not v.is_valid({"task": "t", "tree": {"pick": {"objekt": "cup_a"}}})
    assert not v.is_valid({"task": "t", "tree": {"pick": {}}})  # 'object' is required
    r = run_cli("schema", "--task", "tasks/lift_cups_and_wipe.yaml")
    assert r.returncode == 0 and json.loads(r.stdout) == schema


def test_skills_lists_every_kind_with_fields():
    r = run_cli("skills", "--json")
    assert r.returncode == 0, r.stderr
    cat = json.loads(r.stdout)
    reg = base_registry()
    listed = {n["kind"]: n for n in cat["nodes"]}
    assert set(listed) == {nt.kind for nt in reg.nodes() if nt.spec.written}
    close = listed["close_gripper"]
    assert close["motion"] is True and "NO_CONTACT" in close["reasons"] and close["doc"].startswith("Close")
    force = next(f for f in close["fields"] if f["name"] == "max_force_n")
    assert (force["type"], force["unit"], force["default"], force["required"]) == ("float", "N", 20.0, False)
    plan = listed["plan_grasp"]
    assert plan["reads"] == ["object"] and plan["writes"] == ["output"]
    for n in cat["nodes"]:
        assert n["doc"], f"{n['kind']} has no docs"
        for f in n["fields"]:
            assert f["description"], f"{n['kind']}.{f['name']} has no description"
    assert {c["kind"] for c in cat["criteria"]} >= {"object_lifted", "object_at"}


def test_skills_text_and_task_plugins():
    r = run_cli("skills", "--task", "tasks/lift_cups_and_wipe.yaml", "wipe", "pick")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "wipe  [leaf, motion (Safety-wrapped), from ../plugins/wipe.py]" in out
    assert "    - height_m: float [m], range [0.01, 0.3], default 0.03. TCP height above the table top while sweeping (m)." in out
    assert "    failure reasons: IK_UNREACHABLE, TRACKING" in out
    assert ("pick(object: str, lift_m: float = 0.1, force_n: float = 20.0, grasps: key = '{grasps}', "
            "grasp: key = '{grasp}')") in out
    r = run_cli("skills", "wipe")
    assert r.returncode == 2 and "unknown node kind or success criterion 'wipe'" in r.stderr
    # Success criteria are looked up by name too.
    r = run_cli("skills", "object_lifted")
    assert r.returncode == 0, r.stderr
    assert "  object_lifted: The object's centre rose at least" in r.stdout
    assert "    - min_height_m: float [m], range (0, 1], required. Required rise above the start (m)." in r.stdout


def test_declared_reasons_are_the_documented_ones():
    """Every built-in kind that declares ``REASONS`` explains each of them in its docstring, in that
    order: the declaration is what `bt skills` lists and `on_failure` accepts, the docstring says when."""
    from bt_manip.catalog import declared_reasons, doc_reasons

    declared = {nt.kind: declared_reasons(nt) for nt in base_registry().nodes()}
    assert {"close_gripper", "lift", "check", "timeout", "reset_estop"} <= {k for k, v in declared.items() if v}
    for nt in base_registry().nodes():
        if declared[nt.kind] is not None:
            assert list(declared[nt.kind]) == doc_reasons(nt.doc), nt.kind


def test_a_kind_is_listed_with_the_reasons_it_declares():
    """A leaf whose docstring names no code but which declares one: the catalog lists it and the
    loader accepts it in `on_failure`; a subclass that declares nothing does not inherit it."""
    from typing import ClassVar

    from bt_manip.catalog import describe_kind, known_reasons
    from bt_manip.skills.base import Skill
    from bt_manip.spec.base import NodeSpec

    class ProbeSpec(NodeSpec):
        """A probe."""

    class Probe(Skill):
        """SUCCESS at once."""

        REASONS: ClassVar[tuple[str, ...]] = ("PROBE_LOST",)

    class Quiet(Probe):
        """SUCCESS at once, and it says nothing of failing."""

    reg = base_registry()
    reg.register("probe", ProbeSpec, Probe)
    reg.register("quiet_probe", ProbeSpec, Quiet)
    assert describe_kind(reg.get("probe"))["reasons"] == ["PROBE_LOST"]
    assert describe_kind(reg.get("quiet_probe"))["reasons"] == []
    assert "PROBE_LOST" in known_reasons(reg)
    assert "PROBE_LOST" not in known_reasons(base_registry())


def test_tutorial_shows_what_bt_skills_prints():
    """docs/tutorial.md quotes `bt skills close_gripper`; the quote is the command's output now."""
    text = (ROOT / "docs" / "tutorial.md").read_text()
    start = text.index("    $ bt skills close_gripper\n") + len("    $ bt skills close_gripper\n")
    end = text.index("\n\n`bt skills` alone", start)
    quoted = "\n".join(line[4:] for line in text[start:end].splitlines())
    r = run_cli("skills", "close_gripper")
    assert r.returncode == 0, r.stderr
    assert quoted == r.stdout.rstrip("\n"), "docs/tutorial.md section 2 is stale: paste `bt skills close_gripper`"


def _walk(d):
    yield d
    for c in d["children"]:
        yield from _walk(c)


def test_show_json_expands_subtrees_and_shows_safety():
    r = run_cli("show", "tasks/lift_cups_and_wipe.yaml", "--format", "json")
    assert r.returncode == 0, r.stderr
    root = json.loads(r.stdout)
    nodes = list(_walk(root))
    for n in nodes:
        assert set(n) >= {"name", "kind", "motion", "children"}
    uses = [n for n in nodes if n["kind"] == "subtree"]
    assert [u["subtree"] for u in uses if u["subtree"] in ("pick", "put_back")] == ["pick", "put_back", "pick"]
    assert uses[0]["args"] == {"object": "cup_a", "lift_m": 0.05, "grasps": "{grasps_a}"}
    motion = [n for n in nodes if n["motion"]]
    assert {n["kind"] for n in motion} >= {"approach", "close_gripper", "lift", "retreat", "open_gripper", "wipe"}
    parents = {id(c): p for p in nodes for c in p["children"]}
    for n in motion:  # every motion node sits directly under its Safety wrapper
        assert parents[id(n)]["kind"] == "safety" and parents[id(n)]["name"] == f"Safety[{n['name']}]"
    spec = bt_manip.load_task(TASKS / "lift_cups_and_wipe.yaml")
    assert len(nodes) == sum(1 for _ in spec.tree.walk()) + len(motion)


def test_show_ascii_and_dot():
    r = run_cli("show", "tasks/pick_cup_twice.yaml")
    assert r.returncode == 0
    assert "lift_and_return(object=cup) (subtree)" in r.stdout and "Safety[lift] (safety)" in r.stdout
    # Blackboard keys as scoped per use; a key passed in through a parameter is the caller's.
    assert ("plan_grasp  [reads {lift_and_return@1/pick@1/estimate}; "
            "writes {lift_and_return@1/pick@1/grasps}]") in r.stdout
    r = run_cli("show", "tasks/pick_cup.yaml", "--format", "json")
    leaves = {n["kind"]: n for n in _walk(json.loads(r.stdout)) if not n["children"]}
    assert leaves["plan_grasp"]["reads"] == ["cup"] and leaves["plan_grasp"]["writes"] == ["grasps"]
    r = run_cli("show", "tasks/pick_cup_twice.yaml")
    r = run_cli("show", "tasks/pick_cup_twice.yaml", "--format", "dot")
    assert r.stdout.startswith("digraph bt {") and "shape=folder" in r.stdout and "shape=octagon" in r.stdout


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz 'dot' is not installed")
def test_show_png(tmp_path):
    out = tmp_path / "tree.png"
    r = run_cli("show", "tasks/checklist.yaml", "--png", str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_show_png_without_graphviz(tmp_path):
    import subprocess
    import sys

    env = dict(os.environ, PATH=str(Path(sys.executable).parent))  # python, but no 'dot'
    r = subprocess.run([sys.executable, "-m", "bt_manip", "show", "tasks/checklist.yaml", "--png",
                        str(tmp_path / "t.png")], cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--png: graphviz 'dot' was not found on PATH; install graphviz" in r.stderr
    assert not (tmp_path / "t.png").exists()


def _yaml_blocks(text: str) -> list[str]:
    import re

    return re.findall(r"```yaml\n(.*?)```", text, flags=re.S)


def test_tutorial_examples_are_what_bt_does(tmp_path):
    """The tutorial's complete task files validate, and its error listing is what bt prints."""
    text = (ROOT / "docs" / "tutorial.md").read_text()
    blocks = _yaml_blocks(text)
    d = tmp_path / "tasks"
    (d / "lib").mkdir(parents=True)
    (tmp_path / "sim").symlink_to(ROOT / "sim")
    (d / "lib" / "pick_place.yaml").write_text((TASKS / "lib" / "pick_place.yaml").read_text())
    full = [b for b in blocks if b.lstrip().startswith(("# yaml-language-server", "task:"))]
    assert len(full) >= 3
    for i, b in enumerate(full):
        (d / f"doc{i}.yaml").write_text(b)
    r = run_cli("validate", *[f"tasks/doc{i}.yaml" for i in range(len(full))], cwd=tmp_path)
    bad = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    # exactly one block is the tutorial's example of mistakes; the others are valid
    listing = text.split("$ bt validate tasks/my_first.yaml\n", 1)[1].split("\n\n", 1)[0]
    expected = [line.strip() for line in listing.splitlines() if line.strip().startswith("error:")]
    wrong = next(i for i, b in enumerate(full) if "task: my_first" in b)
    assert [line.replace(f"tasks/doc{wrong}.yaml", "tasks/my_first.yaml") for line in bad] == expected
    assert r.stdout.count("ok: ") == len(full) - 1
