"""Condition leaves: object_in_gripper and human_clear on the real plant, check on the blackboard."""

from __future__ import annotations

import textwrap

import pytest
from py_trees.common import Status

import bt_manip
from bt_manip.builder import build_tree, setup_tree
from bt_manip.errors import TaskError
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task

from .conftest import SIM, TASKS


def _load(tmp_path, text: str):
    p = tmp_path / "t.yaml"
    p.write_text(textwrap.dedent(text).replace("{SIM}", str(SIM)))
    return bt_manip.load_task(p)


def test_object_in_gripper_senses_contacts_and_opening(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_two_cups.yaml
        tree:
          sequence:
            - inverter: {child: {object_in_gripper: {name: before}}}
            - detect_object: {target: cup_a, output: "{est}"}
            - plan_grasp: {object: "{est}", output: "{grasps}"}
            - approach: {grasp: "{grasps}"}
            - close_gripper: {max_force_n: 20}
            - object_in_gripper: {object: cup_a, name: held}
            - object_in_gripper: {name: any}
            - inverter: {child: {object_in_gripper: {object: cup_b, name: other}}}
            - inverter: {child: {object_in_gripper: {object: cup_a, width_tolerance_m: 0.0002, name: tight}}}
        """)
    r = run_task(spec)
    assert r["exit_code"] == 0, r["failure"]
    notes = [f["message"] for f in r["failures"]]
    assert notes[0].startswith("an object is not between the fingers [contacts left 0, right 0, opening")
    assert notes[1].startswith("the fingers hold cup_a, not cup_b [opening 0.07")
    # the 70 mm cup between the fingers: the opening is within a millimetre, not within 0.2 mm
    assert notes[2].startswith("opening 0.07") and "does not fit cup_a (widths 0.070 m, off by 0.000" in notes[2]
    assert [f["reason"] for f in r["failures"]] == ["NOT_HELD"] * 3


def test_object_in_gripper_unknown_object_at_load(tmp_path):
    with pytest.raises(TaskError) as ei:
        _load(tmp_path, "task: t\nscene: {SIM}/table_cup.yaml\ntree: {object_in_gripper: {object: cupp}}\n")
    assert str(ei.value).endswith("tree.object_in_gripper.object: no object 'cupp' in the scene (did you mean "
                                  "'cup'?); objects: cup")


def test_plan_place_unknown_container_lists_the_objects(tmp_path):
    with pytest.raises(TaskError) as ei:
        _load(tmp_path, "task: t\nscene: {SIM}/table_cup.yaml\ntree:\n  sequence:\n"
                        '    - detect_object: {target: cup, output: "{cup}"}\n'
                        '    - plan_place: {container: tary, object: "{cup}", grasp: "{g}", output: "{s}"}\n')
    msgs = [str(d) for d in ei.value.diagnostics]
    assert any(m.endswith("tree.sequence[1].plan_place.container: no object 'tary' in the scene; objects: cup")
               for m in msgs), msgs


def test_human_clear_reads_the_monitor(tmp_path):
    spec = _load(tmp_path, "task: t\nscene: {SIM}/table_cup.yaml\ntree: {human_clear: {min_distance_m: 0.5}}\n")
    plant = Plant(load_scene(SIM / "table_cup.yaml"))
    try:
        tree = build_tree(spec)
        setup_tree(tree, plant)
        results = []
        for d in (None, 0.8, 0.5, 0.49, None):
            plant.safety.human_distance_m = d
            tree.tick()
            results.append((tree.root.status, tree.root.feedback_message))
    finally:
        plant.close()
    assert [s for s, _ in results] == [Status.SUCCESS, Status.SUCCESS, Status.SUCCESS, Status.FAILURE, Status.SUCCESS]
    assert results[0][1] == "nobody near [limit 0.50 m]"
    assert results[1][1] == "clear [nearest person 0.800 m >= 0.50 m]"
    assert results[3][1] == "HUMAN_NEAR: a person is 0.490 m from the robot (< 0.50 m)"


def test_guarded_pick_stops_when_a_person_comes_near():
    """A person walks up during the pick: the guard's human_clear fails and the motion is halted."""
    spec = bt_manip.load_task(TASKS / "pick_cup_guarded.yaml")
    r = run_task(spec, scene=SIM / "table_cup_human_approach.yaml")
    assert r["exit_code"] == 1
    f = r["failure"]
    assert (f["reason"], f["node"]) == ("HUMAN_NEAR", "tree.sequence[2].timeout.child.guard.condition.human_clear")
    assert 0.45 < r["safety"]["min_human_distance_m"] < 0.5
    cup = r["objects"]["cup"]
    assert abs(cup["position_m"][2] - cup["initial_position_m"][2]) < 0.002  # nothing was lifted


@pytest.mark.parametrize("op, value, got, ok", [
    ("eq", 3, 3, True), ("ne", 3, 3, False), ("lt", 3, 2.5, True), ("le", 3, 3, True),
    ("gt", 3, 3, False), ("ge", "b", "c", True), ("in", ["auto", "manual"], "auto", True),
    ("in", [1, 2], 3, False),
])
def test_check_ops(tmp_path, op, value, got, ok):
    spec = _load(tmp_path, f"""\
        task: t
        blackboard: {{x: {got!r}}}
        tree:
          sequence:
            - set_value: {{key: "{{x}}", value: {got!r}}}
            - check: {{key: "{{x}}", op: {op}, value: {value!r}, reason: NOPE}}
        """)
    r = run_task(spec)
    assert r["status"] == ("SUCCESS" if ok else "FAILURE")
    if not ok:
        assert r["failure"]["reason"] == "NOPE"


def test_check_type_mismatch_at_run_time(tmp_path):
    # A value known only when it is written (a for_each item; a set_value literal is judged at load).
    spec = _load(tmp_path, """\
        task: t
        blackboard: {lists: [[1, 2]]}
        tree:
          for_each: {items: "{lists}", item: "{x}", child: {check: {key: "{x}", op: lt, value: 3}}}
        """)
    r = run_task(spec)
    assert r["failure"]["reason"] == "TYPE_MISMATCH"
    assert r["failure"]["message"].startswith("cannot compare {x} = [1, 2] < 3:")


@pytest.mark.parametrize("body, message", [
    ('{key: "{n}", op: lt, value: [1]}', "4:10: tree.check: value must be a number, string, true/false or "
                                             "null for op 'lt' (got [1])"),
    ('{key: "{n}", op: in, value: 3}', "4:10: tree.check: op 'in' needs a list value (got 3)"),
    ('{key: "{n}", op: eq, value: {a: 1}}', "4:10: tree.check: value must be a number, string, true/false or "
                                             "null for op 'eq' (got {'a': 1})"),
    ('{key: "{n}", op: eq, value: three}', "4:38: tree.check.value: '{n}' starts as 3 (number) and nothing "
                                           "writes it; comparing it with 'three' (str) with 'eq' is always false"),
    ('{key: "{n}", op: ge, value: true}', "4:10: tree.check: op 'ge' orders numbers or strings (got True)"),
    ('{key: "{n}", op: gt, value: "2"}', "4:38: tree.check.value: '{n}' starts as 3 (number) and nothing writes "
                                         "it; it cannot be ordered against '2' (str)"),
    ('{key: "{n}", op: in, value: [a, b]}', "4:38: tree.check.value: '{n}' starts as 3 (number) and nothing "
                                            "writes it; the list holds only str: the check can never hold"),
    ('{key: "{m}", op: eq, value: 3}', "4:16: tree.check.key: reads blackboard key '{m}' that no earlier node "
                                       "writes (did you mean '{n}'?)"),
])
def test_check_types_at_load(tmp_path, body, message):
    p = tmp_path / "t.yaml"
    p.write_text(f"task: t\nblackboard: {{n: 3}}\ntree:\n  check: {body}\n")
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(p)
    assert str(ei.value) == f"{p}:{message}"
