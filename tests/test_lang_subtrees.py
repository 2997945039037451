"""Subtrees with parameters and includes: substitution, key scopes, and errors at the right place."""

from __future__ import annotations

import textwrap

import py_trees
import pytest

import bt_manip
from bt_manip.builder import build_tree, setup_tree
from bt_manip.errors import TaskError
from bt_manip.runner import run_task


def write(tmp_path, name: str, text: str):
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def messages(path) -> list[str]:
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(path)
    return [str(d) for d in ei.value.diagnostics]


STORE = """\
    subtrees:
      store:
        description: Keep a value under a local key, check it, and hand it out.
        params:
          v: int
          out: {type: key, default: "{unused}"}
          label: {type: str, default: "store"}
        tree:
          sequence:
            name: "${label} $$${v}"
            children:
              - set_value: {key: "{local}", value: $v}
              - check: {key: "{local}", op: eq, value: $v}
              - set_value: {key: $out, value: $v}
    """


def test_parameters_substitute_with_types(tmp_path):
    p = write(tmp_path, "t.yaml", "task: t\n" + textwrap.dedent(STORE) + textwrap.dedent("""\
        tree:
          store: {v: 3, label: keep}
        """))
    spec = bt_manip.load_task(p)
    use = spec.tree
    assert (use.kind, use.subtree, use.args) == ("subtree", "store", {"v": 3, "label": "keep"})
    seq = use.child
    assert seq.name == "keep $3"  # ${label} as text, $$ a literal $
    first = seq.children[0]
    assert first.value == 3 and isinstance(first.value, int)
    assert first.path == "tree.store.sequence.children[0].set_value"


def test_each_use_has_its_own_key_scope(tmp_path):
    p = write(tmp_path, "t.yaml", "task: t\n" + textwrap.dedent(STORE) + textwrap.dedent("""\
        tree:
          sequence:
            - store: {v: 3, out: "{three}"}
            - store: {v: 4, out: "{four}"}
            - check: {key: "{three}", op: eq, value: 3}
            - check: {key: "{four}", op: eq, value: 4}
        """))
    spec = bt_manip.load_task(p)
    first, second = spec.tree.children[0].child, spec.tree.children[1].child
    assert first.children[0].bb_writes() == {"key": "store@1/local"}
    assert second.children[0].bb_writes() == {"key": "store@2/local"}
    assert first.children[2].bb_writes() == {"key": "three"}  # passed out through a key parameter
    tree = build_tree(spec)
    setup_tree(tree, None)
    tree.tick()
    assert tree.root.status == py_trees.common.Status.SUCCESS
    ns = tree.bt_run.namespace
    bb = py_trees.blackboard.Blackboard
    assert (bb.get(f"{ns}/store@1/local"), bb.get(f"{ns}/store@2/local")) == (3, 4)
    assert (bb.get(f"{ns}/three"), bb.get(f"{ns}/four")) == (3, 4)


def test_a_local_key_is_not_visible_outside(tmp_path):
    p = write(tmp_path, "t.yaml", "task: t\n" + textwrap.dedent(STORE) + textwrap.dedent("""\
        tree:
          sequence:
            - store: {v: 3}
            - check: {key: "{local}", op: eq, value: 3}
        """))
    (msg,) = messages(p)
    assert msg == (f"{p}:19:20: tree.sequence[1].check.key: reads blackboard key '{{local}}' that no "
                   "earlier node writes; '{local}' is written inside the subtree use tree.sequence[0].store (store), "
                   "where keys are local; pass it out with a key parameter (params: {local: {type: key}}, and "
                   "$local for \"{local}\" in its tree) and give the use local: \"{local}\"")


def test_key_parameters_pass_keys_in(tmp_path):
    p = write(tmp_path, "t.yaml", """\
        task: t
        blackboard: {limit: 5}
        subtrees:
          below:
            params: {key_in: key, bound: float}
            tree: {check: {key: $key_in, op: lt, value: $bound}}
        tree:
          sequence:
            - below: {key_in: "{limit}", bound: 6}
            - inverter: {child: {below: {key_in: "{limit}", bound: 4}}}
        """)
    r = run_task(bt_manip.load_task(p))
    assert (r["status"], r["exit_code"]) == ("SUCCESS", 0)


def test_nested_subtrees_and_parameters_passed_through(tmp_path):
    p = write(tmp_path, "t.yaml", "task: t\n" + textwrap.dedent(STORE) + textwrap.dedent("""\
          twice:
            params: {v: int, out: key}
            tree:
              sequence:
                - store: {v: $v}
                - store: {v: $v, out: $out}
        tree:
          sequence:
            - twice: {v: 7, out: "{seven}"}
            - check: {key: "{seven}", op: eq, value: 7}
        """))
    spec = bt_manip.load_task(p)
    inner = spec.tree.children[0].child.children
    assert inner[0].child.children[0].bb_writes() == {"key": "twice@1/store@1/local"}
    assert inner[1].child.children[2].bb_writes() == {"key": "seven"}
    assert run_task(spec)["exit_code"] == 0


def test_include_relative_to_the_including_file(tmp_path):
    write(tmp_path, "pyproject.toml", "")  # tasks/ and lib/ are one project (bt_manip.spec.paths)
    write(tmp_path, "lib/a.yaml", "include: [more/b.yaml]\n" + textwrap.dedent(STORE))
    write(tmp_path, "lib/more/b.yaml", """\
        subtrees:
          nothing:
            tree: success
        """)
    p = write(tmp_path, "tasks/t.yaml", """\
        task: t
        include: [../lib/a.yaml]
        tree:
          sequence: [{store: {v: 1}}, nothing]
        """)
    spec = bt_manip.load_task(p)
    assert set(spec.subtrees) == {"store", "nothing"}
    assert spec.files[1:] == (str(tmp_path / "lib/a.yaml"), str(tmp_path / "lib/more/b.yaml"))


def test_include_cycle_names_the_chain(tmp_path):
    write(tmp_path, "lib/a.yaml", "include: [b.yaml]\nsubtrees: {a: {tree: success}}\n")
    write(tmp_path, "lib/b.yaml", "include: [a.yaml]\nsubtrees: {b: {tree: success}}\n")
    p = write(tmp_path, "t.yaml", "task: t\ninclude: [lib/a.yaml]\ntree: a\n")
    (msg,) = messages(p)
    assert msg == (f"{tmp_path}/lib/b.yaml:1:11: include[0]: include cycle: {p} -> {tmp_path}/lib/a.yaml -> "
                   f"{tmp_path}/lib/b.yaml -> {tmp_path}/lib/a.yaml")


def test_include_missing_file_names_the_path_tried(tmp_path):
    p = write(tmp_path, "t.yaml", "task: t\ninclude: [lib/none.yaml]\ntree: success\n")
    (msg,) = messages(p)
    assert msg == f"{p}:2:11: include[0]: include file not found: lib/none.yaml (tried {tmp_path}/lib/none.yaml)"


def test_including_a_task_file_is_one_error_at_the_include(tmp_path):
    write(tmp_path, "other.yaml", "task: other\ntree: success\n")
    p = write(tmp_path, "t.yaml", "task: t\ninclude: [other.yaml]\ntree: success\n")
    (msg,) = messages(p)
    assert msg.startswith(f"{p}:2:11: include[0]: other.yaml is a task file (it has 'task' and 'tree'), not a "
                          "library: include takes files with only 'description', 'include' and 'subtrees'"), msg


# -- errors, each at its place ---------------------------------------------------------------------
def test_argument_errors_at_the_use_site(tmp_path):
    p = write(tmp_path, "t.yaml", "task: t\n" + textwrap.dedent(STORE) + textwrap.dedent("""\
        tree:
          sequence:
            - store: {vv: 3}
            - store: {v: three}
        """))
    msgs = messages(p)
    assert msgs == [
        f"{p}:18:7: tree.sequence[0].store: missing required parameter 'v' (int) of subtree 'store'; declared at {p}:6:7",
        f"{p}:18:15: tree.sequence[0].store.vv: unknown parameter 'vv' of subtree 'store' (did you mean 'v'?); "
        f"parameters: v, out, label (defined at {p}:3:3)",
        f"{p}:19:18: tree.sequence[1].store.v: parameter 'v' of subtree 'store' is int: expected an integer "
        f"(got 'three') (declared at {p}:6:7)",
    ]


def test_wrong_type_after_substitution_names_use_and_field(tmp_path):
    lib = write(tmp_path, "lib/grip.yaml", """\
        subtrees:
          grip:
            params: {force: {type: any, default: 20}}
            tree:
              close_gripper: {max_force_n: $force}
        """)
    p = write(tmp_path, "t.yaml", f"""\
        task: t
        scene: {bt_manip.__path__[0]}/../sim/table_cup.yaml
        include: [lib/grip.yaml]
        tree:
          sequence:
            - grip: {{force: 500}}
            - grip: {{force: soft}}
            - grip: {{}}
        """)
    msgs = messages(p)
    assert msgs == [
        f"{p}:6:21: tree.sequence[0].grip.close_gripper.max_force_n: 500.0 N is above the task's safety limit "
        f"max_grip_force_n = 40.0 N; the largest value allowed is 40.0 N (from parameter "
        f"'force' of subtree 'grip' used at {p}:6:7; the field is at {lib}:5:36)",
        f"{p}:7:21: tree.sequence[1].grip.close_gripper.max_force_n: expected a number (got 'soft') (from "
        f"parameter 'force' of subtree 'grip' used at {p}:7:7; the field is at {lib}:5:36)",
    ]


def test_errors_inside_included_bodies_name_the_use(tmp_path):
    lib = write(tmp_path, "lib/bad.yaml", """\
        subtrees:
          bad:
            params: {n: {default: 1}}
            tree:
              sequence:
                - retry: {atempts: 2, child: success}
                - check: {key: "{nowhere}", value: $m}
        """)
    p = write(tmp_path, "t.yaml", """\
        task: t
        include: [lib/bad.yaml]
        tree:
          sequence: [bad, bad]
        """)
    msgs = messages(p)
    # reported once although the subtree is used twice
    assert msgs == [
        f"{lib}:6:19: tree.sequence[0].bad.sequence[0].retry.atempts: unknown key 'atempts' (did you mean "
        f"'attempts'?) (in subtree 'bad' used at {p}:4:14)",
        f"{lib}:7:24: tree.sequence[0].bad.sequence[1].check.key: reads blackboard key '{{nowhere}}' (the key "
        f"of this subtree use: bad@1/nowhere) that no earlier node writes (in subtree 'bad' used at {p}:4:14)",
        f"{lib}:7:44: subtrees.bad.tree.sequence[1].check.value: unknown parameter '$m' of subtree 'bad'; "
        f"parameters: n (in subtree 'bad' used at {p}:4:14)",
    ]


def test_definition_errors(tmp_path):
    p = write(tmp_path, "t.yaml", """\
        task: t
        subtrees:
          lift: {tree: success}
          a:
            params: {x: flaot, name: str, y: {type: int, default: 1.5}}
            tree: success
          b: {params: {}}
          c: {tree: c}
        tree:
          sequence: [c, {d: {}}]
        """)
    msgs = messages(p)
    assert msgs == [
        f"{p}:3:3: subtrees.lift: subtree 'lift' has the name of a node kind; choose another name",
        f"{p}:5:17: subtrees.a.params.x: unknown parameter type 'flaot' (did you mean 'float'?); types: str, int, "
        "float, bool, key, list, any (or {type: ..., default: ...})",
        f"{p}:5:24: subtrees.a.params.name: 'name' is reserved (the display name of a use); rename the parameter",
        f"{p}:5:59: subtrees.a.params.y.default: default of parameter 'y' (int): expected an integer (got 1.5)",
        f"{p}:7:6: subtrees.b: subtree 'b' has no 'tree'",
        f"{p}:8:13: tree.sequence[0].c.c: subtree 'c' uses itself (c -> c); a subtree cannot contain itself "
        f"(in subtree 'c' used at {p}:10:14)",
        f"{p}:10:18: tree.sequence[1].d: unknown node kind 'd'",
    ]


def test_parameter_reference_outside_a_subtree(tmp_path):
    p = write(tmp_path, "t.yaml", 'task: t\ntree: {failure: {reason: $why, name: "$$5 ok"}}\n')
    msg = messages(p)[0]  # (the unsubstituted text then also fails the reason pattern)
    assert msg == (f"{p}:2:26: tree.failure.reason: '$why' refers to a subtree parameter, but this is not "
                   "inside a subtree (write '$$why' for a literal '$')")
    # A node written as a parameter reference is reported once, not again as an unknown kind.
    p = write(tmp_path, "t2.yaml", "task: t\ntree:\n  sequence:\n    - $objekt\n")
    assert messages(p) == [f"{p}:4:7: tree.sequence[0]: '$objekt' refers to a subtree parameter, but this is not "
                           "inside a subtree (write '$$objekt' for a literal '$')"]


def test_duplicate_subtree_across_files(tmp_path):
    write(tmp_path, "lib/a.yaml", "subtrees: {s: {tree: success}}\n")
    p = write(tmp_path, "t.yaml", "task: t\ninclude: [lib/a.yaml]\nsubtrees: {s: {tree: failure}}\ntree: s\n")
    (msg,) = messages(p)
    assert msg == f"{p}:3:12: subtrees.s: subtree 's' is already defined at {tmp_path}/lib/a.yaml:1:12"


def test_library_file_is_not_a_task(tmp_path):
    p = write(tmp_path, "lib.yaml", "subtrees: {s: {tree: success}}\n")
    (msg,) = messages(p)
    assert "it is a library for 'include:', not a task" in msg
    from bt_manip.spec.loader import load_library

    assert load_library(p).subtrees == {"s": "s()"}


def test_library_pick_hands_out_the_grasp_taken_for_place(tmp_path):
    """The library's ``pick`` passes out the grasp approach took (its ``grasp`` key parameter), so a
    task can put the object down with ``place`` after it: on the plant, the cup is lifted, then set
    back on the table and let go."""
    from pathlib import Path

    tasks = Path(__file__).resolve().parents[1] / "tasks"
    task = write(tmp_path, "t.yaml", f"""\
        task: pick_then_place
        scene: {tasks.parent / 'sim' / 'table_cup.yaml'}
        include: [{tasks / 'lib' / 'pick_place.yaml'}]
        tree:
          sequence:
            - pick: {{object: cup, lift_m: 0.08, grasp: "{{g}}"}}
            - place: {{grasp: "{{g}}"}}
            - retreat: {{distance_m: 0.1}}
        """)
    spec = bt_manip.load_task(task)
    r = run_task(spec, seed=2)
    assert r["exit_code"] == 0, r["failure"]
    cup = r["objects"]["cup"]
    assert abs(cup["position_m"][2] - cup["initial_position_m"][2]) < 0.003  # back on the table
    assert [f for f in r["failures"]] == []
    # Without the parameter the key stays local to the use: place cannot read it.
    bad = write(tmp_path, "bad.yaml", task.read_text().replace(', grasp: "{g}"', ""))
    assert any("{g}" in m for m in messages(bad))
