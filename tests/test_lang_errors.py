"""The error catalogue: every kind of bad input is exit code 2, ``file:line:col``, no traceback, and
nothing runs (no report, no recording). Each case runs ``bt run`` in-process on a fresh file."""

from __future__ import annotations

import textwrap
import time

import pytest

from bt_manip.cli.main import main

from .conftest import ROOT, SIM

CASES = {
    "duplicate_key": (
        {"t.yaml": "task: a\ntree: success\ntask: b\n"},
        ["{d}/t.yaml:3:1: task: duplicate key 'task' (first defined at line 1)"],
    ),
    "duplicate_key_with_other_errors": (
        # a duplicate key is one error among the others of the file (the first value is kept), in
        # the task and in an included library
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ninclude: [lib.yaml]\ntree:\n  sequence:\n"
                   "    - lift: {height_m: 0.1, height_m: 0.2}\n    - lfit: {}\n    - up: {}\n",
         "lib.yaml": "subtrees:\n  up:\n    tree: {lift: {height_m: 0.1}}\n    tree: success\n"},
        ["{d}/t.yaml:6:29: tree.sequence[0].lift.height_m: duplicate key 'height_m' (first defined at line 6, "
         "column 14)",
         "{d}/t.yaml:7:7: tree.sequence[1].lfit: unknown node kind 'lfit' (did you mean 'lift'?)",
         "{d}/lib.yaml:4:5: subtrees.up.tree: duplicate key 'tree' (first defined at line 3)"],
    ),
    "unknown_top_key": (
        {"t.yaml": "task: a\ntick_hzz: 10\ntree: success\n"},
        ["{d}/t.yaml:2:1: tick_hzz: unknown key 'tick_hzz' (did you mean 'tick_hz'?)"],
    ),
    "unknown_field": (
        {"t.yaml": "task: a\ntree:\n  retry: {attemps: 2, child: success}\n"},
        ["{d}/t.yaml:3:11: tree.retry.attemps: unknown key 'attemps' (did you mean 'attempts'?)"],
    ),
    "unknown_kind": (
        {"t.yaml": "task: a\ntree:\n  sequence: [succes]\n"},
        ["{d}/t.yaml:3:14: tree.sequence[0].succes: unknown node kind 'succes' (did you mean 'success'?)"],
    ),
    "wrong_type": (
        {"t.yaml": "task: a\ntree:\n  repeat: {count: twice, child: success}\n"},
        ["{d}/t.yaml:3:19: tree.repeat.count: expected an integer (got 'twice')"],
    ),
    "parallel_synchronise_with_success_on_one": (
        {"t.yaml": "task: a\ntree:\n  parallel: {policy: success_on_one, synchronise: true, children: [success]}\n"},
        ["{d}/t.yaml:3:13: tree.parallel: 'synchronise' applies to policy success_on_all only (success_on_one "
         "ends at the first success); leave it out"],
    ),
    "guard_that_never_finishes": (
        {"t.yaml": "task: a\ntree:\n  guard: {condition: running, child: success}\n"},
        ["{d}/t.yaml:3:22: tree.guard.condition: the condition 'running' never finishes: the guard would never "
         "tick its child; use a condition that succeeds or fails (check, human_clear, object_in_gripper, success)"],
    ),
    "handed_over_without_a_partner": (
        {"t.yaml": "task: a\nscene: s.yaml\ntree: success\nsuccess:\n  - handed_over: {object: cup}\n",
         "s.yaml": "scene: s\nobjects:\n  - {name: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, "
                   "position_m: [0.5, 0.0]}\n"},
        ["{d}/t.yaml:5:18: success[0].handed_over: handed_over is judged on the scene's handover partner, and scene "
         "s.yaml has none (see sim/table_cup_handover.yaml)"],
    ),
    "out_of_range": (
        {"t.yaml": "task: a\ntree:\n  timeout: {duration_s: -1, child: running}\n"},
        ["{d}/t.yaml:3:25: tree.timeout.duration_s: must be > 0.0 s (got -1 s)"],
    ),
    "length_in_cm_or_mm": (
        # 15 for a height in metres is 15 cm as likely as 15 mm: both readings (a reading above the
        # limit is left out: test_yaml_errors' 520 for a position within 3 m)
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n    - lift: {{height_m: 15}}\n"},
        ["{d}/t.yaml:5:24: tree.sequence[0].lift.height_m: must be <= 0.5 m (got 15 m); lengths are in metres: "
         "15 cm would be 0.15, 15 mm 0.015"],
    ),
    "missing_scene": (
        {"t.yaml": "task: a\nscene: ../nowhere.yaml\ntree: success\n"},
        ["{d}/t.yaml:2:8: scene: scene file not found: ../nowhere.yaml (tried {p}/nowhere.yaml)"],
    ),
    "missing_scene_did_you_mean": (
        # a misspelt scene file: the closest *.yaml of that directory, as the task would name it
        {"t.yaml": "task: a\nscene: sim/table_objcts.yaml\ntree: success\n",
         "sim/table_objects.yaml": (SIM / "table_objects.yaml").read_text(),
         "sim/table_cup.yaml": (SIM / "table_cup.yaml").read_text()},
        ["{d}/t.yaml:2:8: scene: scene file not found: sim/table_objcts.yaml (tried {d}/sim/table_objcts.yaml) "
         "(did you mean 'sim/table_objects.yaml'?)"],
    ),
    "missing_include": (
        {"t.yaml": "task: a\ninclude: [lib/x.yaml]\ntree: success\n"},
        ["{d}/t.yaml:2:11: include[0]: include file not found: lib/x.yaml (tried {d}/lib/x.yaml)"],
    ),
    "missing_plugin": (
        {"t.yaml": "task: a\nplugins: [p.py]\ntree: success\n"},
        ["{d}/t.yaml:2:11: plugins[0]: plugin file not found: p.py (tried {d}/p.py)"],
    ),
    "yaml_syntax": (
        {"t.yaml": "task: a\ntree: {sequence: [success\n"},
        ["{d}/t.yaml:3:1: YAML syntax error: expected ',' or ']', but got '<stream end>'"],
    ),
    "yaml_syntax_in_include": (
        {"t.yaml": "task: a\ninclude: [lib.yaml]\ntree: success\n", "lib.yaml": "subtrees:\n  a: {tree: [x\n"},
        ["{d}/lib.yaml:3:1: YAML syntax error: expected ',' or ']', but got '<stream end>'"],
    ),
    "empty_file": ({"t.yaml": "# nothing here\n"}, ["{d}/t.yaml:1:1: file is empty"]),
    "root_not_mapping": (
        {"t.yaml": "- task: a\n"},
        ["{d}/t.yaml:1:1: the top level of a task file must be a mapping with keys 'task', 'tree', ..."],
    ),
    "python_tag": (
        {"t.yaml": "task: a\ntree: !!python/object/apply:os.system [\"touch {d}/pwned\"]\n"},
        ["{d}/t.yaml:2:7: tree: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed: "
         "task files hold plain data only (quote the value if you meant a string)"],
    ),
    "custom_tag": (
        {"t.yaml": "task: a\ntree:\n  lift: {height_m: !metres 0.1}\n"},
        ["{d}/t.yaml:3:20: tree.lift.height_m: YAML tag '!metres' is not allowed"],
    ),
    "read_before_write": (
        {"t.yaml": 'task: a\ntree:\n  sequence:\n    - check: {key: "{n}", value: 1}\n    - set_value: {key: "{n}", value: 1}\n'},
        ["{d}/t.yaml:4:20: tree.sequence[0].check.key: reads blackboard key '{{n}}' that no earlier node writes"],
    ),
    "bb_key_unquoted": (
        # {bottle} unquoted is a YAML mapping: said so once, and the read of the key it was meant to
        # write is not also reported
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                   "    - detect_object: {target: cup, output: {bottle}}\n"
                   '    - plan_grasp: {object: "{bottle}", output: "{grasps}"}\n'},
        ['{d}/t.yaml:5:44: tree.sequence[0].detect_object.output: write "{{bottle}}" in quotes: unquoted, YAML '
         "reads {{bottle}} as a mapping"],
    ),
    "bb_key_without_braces": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                   "    - detect_object: {target: cup, output: bottle}\n"
                   '    - plan_grasp: {object: "{bottle}", output: "{grasps}"}\n'
                   "    - check: {key: grasps, value: 1}\n"},
        ['{d}/t.yaml:5:44: tree.sequence[0].detect_object.output: a blackboard key is written in braces and '
         'quotes: "{{bottle}}"',
         '{d}/t.yaml:6:28: tree.sequence[1].plan_grasp.object: reads blackboard key \'{{bottle}}\' that no earlier '
         "node writes",
         '{d}/t.yaml:7:20: tree.sequence[2].check.key: a blackboard key is written in braces and quotes: "{{grasps}}"'],
    ),
    "bb_key_param_unquoted": (
        {"t.yaml": "task: a\nsubtrees:\n  put:\n    params: {out: key}\n    tree: {set_value: {key: $out, value: 1}}\n"
                   "tree:\n  sequence:\n    - put: {out: {n}}\n    - put: {out: n}\n"
                   '    - check: {key: "{n}", value: 1}\n'},
        ['{d}/t.yaml:8:18: tree.sequence[0].put.out: parameter \'out\' of subtree \'put\' is key: write "{{n}}" in '
         "quotes: unquoted, YAML reads {{n}} as a mapping (declared at {d}/t.yaml:4:14)",
         '{d}/t.yaml:9:18: tree.sequence[1].put.out: parameter \'out\' of subtree \'put\' is key: a blackboard key '
         'is written in braces and quotes: "{{n}}" (declared at {d}/t.yaml:4:14)'],
    ),
    "bb_key_local_to_a_subtree_use": (
        # keys written in a subtree body are local to the use: a read outside says how to pass
        # them out (a key parameter; or, where one defaults to the key, the argument)
        {"t.yaml": textwrap.dedent(f"""\
            task: a
            scene: {SIM}/table_cup.yaml
            subtrees:
              grab:
                params: {{object: str, chosen: {{type: key, default: "{{grasp}}"}}}}
                tree:
                  sequence:
                    - detect_object: {{target: $object, output: "{{est}}"}}
                    - plan_grasp: {{object: "{{est}}", output: "{{grasps}}"}}
                    - approach: {{grasp: "{{grasps}}", chosen: $chosen}}
            tree:
              sequence:
                - grab: {{object: cup}}
                - approach: {{grasp: "{{grasps}}"}}
                - transport: {{grasp: "{{grasp}}", position_m: [0.5, 0.1]}}
            """)},
        ["{d}/t.yaml:14:25: tree.sequence[1].approach.grasp: reads blackboard key '{{grasps}}' that no earlier node "
         "writes; '{{grasps}}' is written inside the subtree use tree.sequence[0].grab (grab), where keys are local; "
         "pass it out with a key parameter (params: {{grasps: {{type: key}}}}, and $grasps for \"{{grasps}}\" in its "
         "tree) and give the use grasps: \"{{grasps}}\"",
         "{d}/t.yaml:15:26: tree.sequence[2].transport.grasp: reads blackboard key '{{grasp}}' that no earlier node "
         "writes; '{{grasp}}' is written inside the subtree use tree.sequence[0].grab (grab), where keys are local "
         "(the default of its key parameter 'chosen'); give the use chosen: \"{{grasp}}\""],
    ),
    "subtree_body_errors_with_a_bad_argument": (
        # a wrong or missing argument does not hide the errors of the subtree's own body: they come
        # in the same round, once, and what the wrong argument would cause in the body is left out
        {"t.yaml": textwrap.dedent(f"""\
            task: a
            scene: {SIM}/table_cup.yaml
            subtrees:
              grab:
                params: {{object: str, force_n: float}}
                tree:
                  sequence:
                    - detect_objct: {{target: $object, output: "{{est}}"}}
                    - close_gripper: {{max_force_n: $force_n}}
                    - detect_object: {{target: $object, output: "{{est}}"}}
            tree:
              sequence:
                - grab: {{object: cup, force_n: strong}}
                - grab: {{force_n: 20}}
            """)},
        ["{d}/t.yaml:8:11: tree.sequence[0].grab.sequence[0].detect_objct: unknown node kind 'detect_objct' (did you "
         "mean 'detect_object'?) (in subtree 'grab' used at {d}/t.yaml:13:7)",
         "{d}/t.yaml:13:36: tree.sequence[0].grab.force_n: parameter 'force_n' of subtree 'grab' is float: expected "
         "a number (got 'strong') (declared at {d}/t.yaml:5:27)",
         "{d}/t.yaml:14:7: tree.sequence[1].grab: missing required parameter 'object' (str) of subtree 'grab'; "
         "declared at {d}/t.yaml:5:14"],
    ),
    "safety_loosened": (
        {"t.yaml": "task: a\nsafety: {max_tcp_speed_mps: 1.5}\ntree: success\n"},
        ["{d}/t.yaml:2:29: safety.max_tcp_speed_mps: 1.5 loosens the safety limit max_tcp_speed_mps; the largest "
         "value allowed is 1.0 m/s"],
    ),
    # blackboard value types: what a key's writer produces must be what its reader takes
    "bb_type_ranked_list_for_one_grasp": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                   '    - detect_object: {target: cup, output: "{cup}"}\n'
                   '    - plan_grasp: {object: "{cup}", output: "{grasps}"}\n'
                   '    - approach: {grasp: "{grasps}"}\n'
                   "    - close_gripper: {max_force_n: 20}\n"
                   '    - transport: {grasp: "{grasps}", position_m: [0.5, 0.1]}\n'},
        ["{d}/t.yaml:9:26: tree.sequence[4].transport.grasp: '{{grasps}}' is plan_grasp's ranked list of grasps "
         "(list[Grasp], written by tree.sequence[1].plan_grasp.output); transport.grasp needs one grasp (Grasp): "
         "use approach's `chosen` key (approach: {{grasp: \"{{grasps}}\", chosen: \"{{grasp}}\"}}, then read \"{{grasp}}\")"],
    ),
    "bb_type_estimate_for_grasp": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                   '    - detect_object: {target: cup, output: "{cup}"}\n'
                   '    - approach: {grasp: "{cup}"}\n'},
        ["{d}/t.yaml:6:25: tree.sequence[1].approach.grasp: '{{cup}}' is detect_object's object estimate "
         "(ObjectEstimate, written by tree.sequence[0].detect_object.output); approach.grasp needs one grasp (Grasp) "
         "or a ranked list of grasps (list[Grasp]): use plan_grasp's `output` key or approach's `chosen` key"],
    ),
    "bb_type_number_for_estimate": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\nblackboard: {{n: 3}}\ntree:\n"
                   '  plan_grasp: {object: "{n}", output: "{grasps}"}\n'},
        ["{d}/t.yaml:5:24: tree.plan_grasp.object: the task's blackboard sets '{{n}}' to 3 (a number); "
         "plan_grasp.object needs an object estimate (ObjectEstimate): use detect_object's `output` key instead "
         "of a value under 'blackboard:'"],
    ),
    "bb_type_set_value_text_for_grasp": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                   '    - set_value: {key: "{g}", value: top}\n'
                   '    - approach: {grasp: "{g}"}\n'},
        ["{d}/t.yaml:6:25: tree.sequence[1].approach.grasp: '{{g}}' is set to 'top' (text) by "
         "tree.sequence[0].set_value; approach.grasp needs one grasp (Grasp) or a ranked list of grasps "
         "(list[Grasp]): use approach's `chosen` key or plan_grasp's `output` key instead of set_value"],
    ),
    "bb_type_for_each_item_of_grasps": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                   '    - detect_object: {target: cup, output: "{cup}"}\n'
                   '    - plan_grasp: {object: "{cup}", output: "{grasps}"}\n'
                   '    - for_each: {items: "{grasps}", item: "{g}", child: {plan_grasp: {object: "{g}", output: "{m}"}}}\n'},
        ["{d}/t.yaml:7:79: tree.sequence[2].for_each.child.plan_grasp.object: '{{g}}' is for_each's grasp (Grasp, "
         "written by tree.sequence[2].for_each.item); plan_grasp.object needs an object estimate (ObjectEstimate): "
         "use detect_object's `output` key"],
    ),
    "check_against_set_value_literals": (
        {"t.yaml": "task: a\nblackboard: {x: 1}\ntree:\n  sequence:\n"
                   '    - set_value: {key: "{x}", value: 3}\n'
                   '    - check: {key: "{x}", op: gt, value: "3"}\n'
                   '    - check: {key: "{x}", op: eq, value: 3}\n'},
        ["{d}/t.yaml:6:42: tree.sequence[1].check.value: '{{x}}' only ever holds 3, 1 (set_value and the task "
         "blackboard); none of it can be ordered against '3' (str)"],
    ),
    "criterion_objects_not_in_scene": (
        {"t.yaml": f"task: a\nscene: {SIM}/table_cup.yaml\ntree: success\nsuccess:\n"
                   "  - all_in_container: {container: tray, objects: [bottle, cupp]}\n"},
        [f"{{d}}/t.yaml:5:35: success[0].all_in_container.container: no object 'tray' in scene {SIM}/table_cup.yaml; "
         "objects: cup",
         f"{{d}}/t.yaml:5:51: success[0].all_in_container.objects[0]: no object 'bottle' in scene {SIM}/table_cup.yaml; "
         "objects: cup",
         f"{{d}}/t.yaml:5:59: success[0].all_in_container.objects[1]: no object 'cupp' in scene {SIM}/table_cup.yaml "
         "(did you mean 'cup'?); objects: cup"],
    ),
    "everything_in_one_pass": (
        {"t.yaml": textwrap.dedent("""\
            task: a
            safety: {max_force_n: 70}
            tree:
              sequence:
                memory: maybe
                children:
                  - lfit: {}
                  - retry: {attempts: 0, child: {check: {key: "{x}", op: lt, value: [1]}}}
                  - check: {key: "{never}", value: 1}
            """)},
        ["{d}/t.yaml:2:23: safety.max_force_n: 70.0 loosens the safety limit max_force_n; the largest value allowed is 50.0 N",
         "{d}/t.yaml:5:13: tree.sequence.memory: expected true or false (got 'maybe')",
         "{d}/t.yaml:7:9: tree.sequence.children[0].lfit: unknown node kind 'lfit' (did you mean 'lift'?)",
         "{d}/t.yaml:8:27: tree.sequence.children[1].retry.attempts: must be >= 1 (got 0)",
         "{d}/t.yaml:8:45: tree.sequence.children[1].retry.child.check: value must be a number, string, "
         "true/false or null for op 'lt' (got [1])",
         "{d}/t.yaml:9:22: tree.sequence.children[2].check.key: reads blackboard key '{{never}}' that no earlier node writes"],
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_error_catalogue(case, tmp_path, monkeypatch, capsys):
    files, expected = CASES[case]
    d = tmp_path / "tasks"
    for name, text in files.items():
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_text(text.replace("{d}", str(d)))
    monkeypatch.chdir(tmp_path)
    report = tmp_path / "report.json"
    code = main(["run", str(d / "t.yaml"), "--report", str(report)])
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.startswith("error: ")]
    want = [f"error: {e.format(d=d, p=tmp_path)}" for e in expected]
    assert code == 2
    assert [line[: len(w)] for line, w in zip(lines, want)] == want and len(lines) == len(want), err
    assert "Traceback" not in err and out == ""
    assert not report.exists() and not (tmp_path / "runs").exists() and not (d / "pwned").exists()


def test_alias_bomb_refused_by_validate(tmp_path, capsys):
    """`bt validate` refuses an alias bomb with exit 2 (the work it does is bounded by the node
    budget: see test_yaml_errors.test_alias_bomb_refused_within_the_node_budget)."""
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, 12):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]")
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines + ["task: bomb", "tree: success"]) + "\n")
    code = main(["validate", str(p)])
    err = capsys.readouterr().err
    assert code == 2
    from bt_manip.yamlpos import MAX_NODES

    assert f"error: {p}:" in err and f"aliases expand to more than {MAX_NODES} nodes" in err and "alias bomb?" in err


def test_cli_subprocess_exit_2_for_every_file_given(tmp_path):
    from .conftest import run_cli

    good = ROOT / "tasks" / "checklist.yaml"
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"task: b\nscene: {SIM}/table_cup.yaml\ntree:\n  detect_object: {{target: mug, output: '{{m}}'}}\n")
    r = run_cli("validate", str(good), str(bad))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"ok: {good}" in r.stdout
    assert f"error: {bad}:4:27: tree.detect_object.target: no object 'mug' in the scene" in r.stderr
    assert "1 of 2 files are invalid" in r.stderr


def test_deep_nesting_and_bad_characters(tmp_path, capsys):
    deep = tmp_path / "deep.yaml"
    deep.write_text("task: a\ntree: " + "[" * 3000 + "]" * 3000 + "\n")
    nul = tmp_path / "nul.yaml"
    nul.write_text("task: a\ntree:\n  sequence: [success]\n  \x00\n")
    assert main(["validate", str(deep), str(nul)]) == 2
    err = capsys.readouterr().err
    assert f"error: {deep}:1:1: nesting too deep to read (more than 200 levels); refused" in err
    assert f"error: {nul}:4:3: character #x0000 is not allowed in YAML" in err
    assert "internal error" not in err


@pytest.mark.parametrize("reader", ["plan_grasp", "approach"])
def test_key_written_in_a_branch_not_taken_is_a_clean_no_value_failure(reader, tmp_path, capsys):
    # validation accepts it (a selector branch writes the key before the read in tick order); at run
    # time the branch is skipped: the reader fails with NO_VALUE naming the task's key, no traceback
    read = ('- plan_grasp: {object: "{cup}", output: "{grasps}"}' if reader == "plan_grasp"
            else '- approach: {grasp: "{grasps}"}')
    p = tmp_path / "t.yaml"
    p.write_text(textwrap.dedent(f"""\
        task: a
        scene: {SIM}/table_cup.yaml
        tree:
          sequence:
            - selector:
                - success
                - sequence:
                    - detect_object: {{target: cup, output: "{{cup}}"}}
                    - plan_grasp: {{object: "{{cup}}", output: "{{grasps}}"}}
            {read}
        """))
    assert main(["validate", str(p)]) == 0
    report = tmp_path / "r.json"
    code = main(["run", str(p), "--no-log", "--report", str(report)])
    out, err = capsys.readouterr()
    assert code == 1 and "Traceback" not in out + err and "exception" not in out
    import json

    f = json.loads(report.read_text())["failure"]
    key = "{cup}" if reader == "plan_grasp" else "{grasps}"
    field = "object" if reader == "plan_grasp" else "grasp"
    assert f["reason"] == "NO_VALUE" and f["node"] == "tree.sequence[1]." + reader, f
    assert f["message"].startswith(f"blackboard key '{key}' has not been written yet: {reader}.{field} reads it"), f
    assert "/bt" not in f["message"]


@pytest.mark.parametrize("command", ["run", "eval"])
def test_scene_override_checked_before_anything_runs(command, tmp_path, monkeypatch, capsys):
    # the task is valid on its own scene; on the scene given with --scene its detect_object target
    # and its criterion's container do not exist: exit 2 before the first tick (no report, no runs/)
    p = tmp_path / "t.yaml"
    p.write_text(f"task: a\nscene: {SIM}/table_clear.yaml\ntree:\n"
                 '  detect_object: {target: box, output: "{box}"}\n'
                 "success:\n  - all_in_container: {container: tray}\n")
    assert main(["validate", str(p)]) == 0
    monkeypatch.chdir(tmp_path)
    report = tmp_path / "r.json"
    other = SIM / "table_cup.yaml"
    args = ["run", str(p)] if command == "run" else ["eval", str(p), "-n", "2", "-j", "1", "--quiet"]
    code = main(args + ["--scene", str(other), "--report", str(report)])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert err.splitlines()[-2:] == [
        f"error: {p}:4:27: tree.detect_object.target: no object 'box' in the scene; objects: cup",
        f"error: {p}:6:35: success[0].all_in_container.container: no object 'tray' in scene {other}; objects: cup"]
    assert "Traceback" not in err and "internal error" not in err
    assert not report.exists() and not (tmp_path / "runs").exists()
    assert main(args + ["--scene", str(tmp_path / "nope.yaml")]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"error: --scene: scene file not found: {tmp_path / 'nope.yaml'} (tried {tmp_path / 'nope.yaml'})")
    # a misspelt --scene: the closest scene file of that directory
    assert main(args + ["--scene", f"{SIM}/table_cpu.yaml"]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"error: --scene: scene file not found: {SIM}/table_cpu.yaml (tried {SIM}/table_cpu.yaml) "
        f"(did you mean '{SIM}/table_cup.yaml'?)")


def test_scene_given_to_run_task_checked_as_the_cli_does(tmp_path, capsys):
    # bt_manip.run_task(spec, scene=...) checks the task against that scene with the messages of
    # bt-run --scene, before the plant is built (no observer is started); so does evaluate(scene=)
    import bt_manip
    from bt_manip.eval import evaluate

    p = tmp_path / "t.yaml"
    p.write_text(f"task: a\nscene: {SIM}/table_clear.yaml\ntree:\n"
                 '  detect_object: {target: box, output: "{box}"}\n'
                 "success:\n  - all_in_container: {container: tray}\n")
    other = SIM / "table_cup.yaml"
    assert main(["run", str(p), "--scene", str(other)]) == 2
    cli = [line.removeprefix("error: ") for line in capsys.readouterr().err.splitlines()[-2:]]
    assert cli == [
        f"{p}:4:27: tree.detect_object.target: no object 'box' in the scene; objects: cup",
        f"{p}:6:35: success[0].all_in_container.container: no object 'tray' in scene {other}; objects: cup"]

    class Started:
        started = False

        def on_start(self, run):
            Started.started = True

        def on_tick(self, run):
            pass

        def on_end(self, run, report):
            pass

    spec = bt_manip.load_task(p)  # valid on its own scene
    with pytest.raises(bt_manip.TaskError) as exc:
        bt_manip.run_task(spec, scene=other, observers=[Started()])
    assert str(exc.value).splitlines() == cli
    assert exc.value.exit_code == 2 and not Started.started
    with pytest.raises(bt_manip.TaskError) as exc:
        evaluate(p, 2, workers=1, scene=other)
    assert str(exc.value).splitlines() == cli

    # handed_over needs the scene's handover partner: table_cup has none
    handover = ROOT / "tasks" / "handover_cup.yaml"
    with pytest.raises(bt_manip.TaskError) as exc:
        bt_manip.run_task(bt_manip.load_task(handover), scene=other)
    assert str(exc.value) == (
        f"{handover}:16:18: success[0].handed_over: handed_over is judged on the scene's handover partner, "
        f"and scene {other} has none (see sim/table_cup_handover.yaml)")


PICK_TASK = ROOT / "tasks" / "pick_cup.yaml"


@pytest.mark.parametrize("argv, message", [
    (["run", str(PICK_TASK), "--no-log", "--report", "/proc/x.json"],
     "--report: cannot write /proc/x.json: cannot create files in /proc"),
    (["run", str(PICK_TASK), "--rerun", "/proc/nope/out.rrd"],
     "--rerun: cannot write /proc/nope/out.rrd: cannot create files in /proc"),
    (["run", str(PICK_TASK), "--no-log", "--trace", "/proc/t.jsonl"],
     "--trace: cannot write /proc/t.jsonl: cannot create files in /proc"),
    (["run", str(PICK_TASK), "--no-log", "--mcap", "{tmp}/file.txt/out.mcap"],
     "--mcap: cannot write {tmp}/file.txt/out.mcap: {tmp}/file.txt is not a directory"),
    (["run", str(PICK_TASK), "--no-log", "--report", "{tmp}"], "--report: cannot write {tmp}: it is a directory"),
    (["schema", "-o", "/proc/schema.json"], "-o: cannot write /proc/schema.json: cannot create files in /proc"),
    (["eval", str(PICK_TASK), "-n", "2", "-j", "1", "--quiet", "--report", "/proc/e.json"],
     "--report: cannot write /proc/e.json: cannot create files in /proc"),
    (["eval", str(PICK_TASK), "-n", "2", "-j", "1", "--quiet", "--record-dir", "{tmp}/file.txt/rec"],
     "--record-dir: cannot write {tmp}/file.txt/rec: {tmp}/file.txt is not a directory"),
])
def test_unwritable_output_paths_exit_2_before_running(argv, message, tmp_path, monkeypatch, capsys):
    (tmp_path / "file.txt").write_text("a file, not a directory\n")
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert code == 2 and err.splitlines() == [f"error: {message.format(tmp=tmp_path)}"], err
    assert "internal error" not in err and "ticks" not in out
    assert elapsed < 20 and not (tmp_path / "runs").exists()  # nothing ran, no recording started
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_blackboard_values_judged_only_when_clearly_wrong(tmp_path, capsys):
    # null is a placeholder that code fills in (tests and plugins do); a list of numbers is no grasp
    p = tmp_path / "t.yaml"
    body = f"scene: {SIM}/table_cup.yaml\ntree:\n  approach: {{grasp: \"{{g}}\"}}\n"
    p.write_text("task: a\nblackboard: {g: null}\n" + body)
    assert main(["validate", str(p)]) == 0
    p.write_text("task: a\nblackboard: {g: [1, 2]}\n" + body)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert (f"error: {p}:5:21: tree.approach.grasp: the task's blackboard sets '{{g}}' to [1, 2] (a list); "
            "approach.grasp needs one grasp (Grasp) or a ranked list of grasps (list[Grasp])") in err


def test_unknown_flag_shows_the_commands_own_usage(capsys):
    from bt_manip.cli.main import run_main

    with pytest.raises(SystemExit) as exc:
        run_main([str(PICK_TASK), "--bogus"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: bt-run [-h] [--seed SEED]") and "bt-run: error: unrecognized arguments: --bogus" in err
    with pytest.raises(SystemExit) as exc:
        main(["validate", str(PICK_TASK), "--bogus"])
    assert exc.value.code == 2 and "bt validate: error: unrecognized arguments: --bogus" in capsys.readouterr().err
