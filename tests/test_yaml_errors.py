"""Load-time errors: position, tree path and message; nothing runs."""

from __future__ import annotations

import pytest

import bt_manip
from bt_manip.errors import TaskError

from .conftest import run_cli


def messages(path) -> list[str]:
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(path)
    return [str(d) for d in ei.value.diagnostics]


def test_unknown_kind_did_you_mean(write_task):
    p = write_task("""\
        task: t
        tree:
          sequence:
            - succes: {}
        """)
    (msg,) = messages(p)
    assert msg == f"{p}:4:7: tree.sequence[0].succes: unknown node kind 'succes' (did you mean 'success'?)"


def test_unknown_key_did_you_mean_and_range(write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          sequence:
            - close_gripper: {max_forse_n: 20}
            - close_gripper: {max_force_n: -5}
        """)
    msgs = messages(p)
    assert f"{p}:5:23: tree.sequence[0].close_gripper.max_forse_n: unknown key 'max_forse_n' (did you mean 'max_force_n'?)" in msgs
    assert f"{p}:6:36: tree.sequence[1].close_gripper.max_force_n: must be > 0.0 N (got -5 N)" in msgs


def test_wrong_type(write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          lift: {height_m: high}
        """)
    (msg,) = messages(p)
    assert msg.startswith(f"{p}:4:20: tree.lift.height_m: expected a number (got 'high')")


def test_duplicate_key(write_task):
    p = write_task("task: a\ntree: success\ntask: b\n")
    (msg,) = messages(p)
    assert msg == f"{p}:3:1: task: duplicate key 'task' (first defined at line 1)"


def test_duplicate_key_reported_with_a_refusal_of_the_file(write_task):
    # a file refused as a whole (not a mapping; a library run as a task) still lists its duplicates
    p = write_task("- {a: 1, a: 2}\n", "list.yaml")
    assert messages(p) == [f"{p}:1:10: [0].a: duplicate key 'a' (first defined at line 1, column 4)",
                           f"{p}:1:1: the top level of a task file must be a mapping with keys 'task', 'tree', ..."]
    p = write_task("subtrees:\n  a: {tree: success}\nsubtrees: {}\n", "lib.yaml")
    assert [m.split(": ", 1)[1] for m in messages(p)] == [
        "subtrees: duplicate key 'subtrees' (first defined at line 1)",
        "this file holds subtrees but no 'task' and 'tree': it is a library for 'include:', not a task (bt "
        "validate checks it as a library)"]


def test_yaml_syntax_error(write_task):
    p = write_task("task: a\ntree: {sequence: [success\n")
    (msg,) = messages(p)
    assert msg.startswith(f"{p}:3:1: YAML syntax error")
    # A tab where YAML wants indentation says how to fix it.
    p = write_task("task: a\ntree:\n\tsuccess\n", "tab.yaml")
    (msg,) = messages(p)
    assert msg == (f"{p}:3:1: YAML syntax error: found character '\\t' that cannot start any token "
                   "(YAML indents with spaces only: replace the tab with spaces)"), msg


def test_empty_file_and_non_mapping_root(write_task):
    assert messages(write_task("", "empty.yaml")) == [f"{write_task('', 'empty.yaml')}:1:1: file is empty"]
    p = write_task("- success\n", "list.yaml")
    (msg,) = messages(p)
    assert "top level of a task file must be a mapping" in msg


def test_python_tags_refused(write_task, tmp_path):
    marker = tmp_path / "pwned"
    p = write_task(f'task: a\ntree: !!python/object/apply:os.system ["touch {marker}"]\n')
    (msg,) = messages(p)
    assert ":2:7: tree: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed" in msg
    assert not marker.exists()


def test_alias_bomb_refused_within_the_node_budget(write_task, monkeypatch):
    """The refusal is bounded by work, not time: no more than MAX_NODES + 1 nodes are built."""
    from bt_manip import yamlpos

    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 9)}]")
    lines += ["task: bomb", "tree: success"]
    p = write_task("\n".join(lines) + "\n")
    built = []
    real = yamlpos._Builder.build

    def counting(self, node, path):
        built.append(1)
        return real(self, node, path)

    monkeypatch.setattr(yamlpos._Builder, "build", counting)
    (msg,) = messages(p)
    assert "alias bomb" in msg and f"more than {yamlpos.MAX_NODES} nodes" in msg
    assert len(built) <= yamlpos.MAX_NODES + 1


def test_blackboard_read_before_write(write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          sequence:
            - plan_grasp: {object: "{cup}", output: "{grasps}"}
            - detect_object: {target: cup, output: "{cup}"}
        """)
    (msg,) = messages(p)
    assert msg == (f"{p}:5:28: tree.sequence[0].plan_grasp.object: reads blackboard key '{{cup}}' "
                   "that no earlier node writes")


def test_safety_loosening_rejected(write_task):
    p = write_task("""\
        task: t
        safety: {max_force_n: 80}
        tree: success
        """)
    (msg,) = messages(p)
    assert msg == (f"{p}:2:23: safety.max_force_n: 80.0 loosens the safety limit max_force_n; "
                   "the largest value allowed is 50.0 N")


def test_grip_force_above_task_limit(write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        safety: {max_grip_force_n: 15}
        tree:
          close_gripper: {max_force_n: 20}
        """)
    (msg,) = messages(p)
    assert "close_gripper.max_force_n: 20.0 N is above the task's safety limit max_grip_force_n = 15.0 N" in msg


def test_missing_scene_file_names_the_path(write_task, tmp_path):
    p = write_task("task: t\nscene: nowhere/scene.yaml\ntree: success\n")
    (msg,) = messages(p)
    assert f"{p}:2:8: scene: scene file not found: nowhere/scene.yaml (tried {tmp_path / 'nowhere/scene.yaml'})" == msg


def test_unknown_scene_object(write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          detect_object: {target: cupp, output: "{c}"}
        """)
    (msg,) = messages(p)
    assert "detect_object.target: no object 'cupp' in the scene (did you mean 'cup'?)" in msg


def test_cli_exit_2_without_traceback(write_task):
    p = write_task("task: t\ntree:\n  sequence: [{lfit: {}}]\n")
    r = run_cli("run", str(p), "--no-log")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert f"{p}:3:15: tree.sequence[0].lfit: unknown node kind 'lfit' (did you mean 'lift'?)" in r.stderr
    assert r.stdout == ""


def test_cli_bad_flag_exit_2():
    r = run_cli("run", "tasks/pick_cup.yaml", "--seed", "minus-one")
    assert r.returncode == 2
    assert "invalid int value" in r.stderr


def test_units_lengths_and_list_sizes_in_messages(write_task):
    """Range errors name the unit, and a value that looks like cm or mm for metres or degrees
    for radians says so; a list of the wrong length says how many values the field takes."""
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        safety: {max_grip_force_n: 10}
        tree:
          sequence:
            - detect_object: {target: cup, output: "{cup}"}
            - plan_grasp: {object: "{cup}", output: "{grasps}", grip_force_n: 30}
            - approach: {grasp: "{grasps}", chosen: "{g}"}
            - lift: {height_m: 15}
            - retreat: {direction: [0, 0]}
            - transport: {grasp: "{g}", position_m: [520, -200, 0], yaw_rad: 90}
            - transport: {grasp: "{g}", position_m: [520, -0.2]}
        """)
    msgs = messages(p)
    assert msgs == [
        f"{p}:7:71: tree.sequence[1].plan_grasp.grip_force_n: 30.0 N is above the task's safety limit "
        "max_grip_force_n = 10.0 N: no skill may close harder, so the plan would count on a grip that never comes; "
        "the largest value allowed is 10.0 N",
        f"{p}:9:24: tree.sequence[3].lift.height_m: must be <= 0.5 m (got 15 m); lengths are in metres: "
        "15 cm would be 0.15, 15 mm 0.015",
        f"{p}:10:28: tree.sequence[4].retreat.direction: expected 3 values (got 2: [0, 0])",
        f"{p}:11:45: tree.sequence[5].transport.position_m: expected 2 values (got 3: [520, -200, 0])",
        f"{p}:11:70: tree.sequence[5].transport.yaw_rad: must be <= 6.2832 rad (got 90 rad); angles are in "
        "radians: 90 deg would be 1.571",
        f"{p}:12:46: tree.sequence[6].transport.position_m[0]: must be <= 3.0 m (got 520 m); lengths are in "
        "metres: 520 mm would be 0.52",
    ], msgs
