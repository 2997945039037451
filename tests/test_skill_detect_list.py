"""detect_objects (a list for for_each), detect_object and object_in_gripper with a target from a
blackboard key, and where a name must still be a literal; on the real plant."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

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


def _tick_once(spec, scene: str, seed: int = 0):
    """Tick the tree once on a fresh plant; (root status, blackboard getter, true object positions)."""
    plant = Plant(load_scene(SIM / scene), seed=seed)
    try:
        tree = build_tree(spec)
        setup_tree(tree, plant)
        tree.tick()
        ns = tree.bt_run.namespace
        import py_trees

        def get(key):
            return py_trees.blackboard.Blackboard.get(f"{ns}/{key}")
        truth = {n: np.array(plant.true_pose(n)[0]) for n in plant.objects}
        return tree.root.status, tree.root.feedback_message, get, truth
    finally:
        plant.close()


def test_detect_objects_lists_every_object_of_the_categories(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_clear.yaml
        tree: {detect_objects: {output: "{all}", order: name}}
        """)
    status, fb, get, truth = _tick_once(spec, "table_clear.yaml")
    assert status.name == "SUCCESS", fb
    found = get("all")
    assert [e.name for e in found] == ["bottle", "box", "cup"]  # the tray is a container: not pickable
    for e in found:  # each estimate where the object really is (horizontal error < 5 mm)
        assert np.linalg.norm(np.array(e.position_m[:2]) - truth[e.name][:2]) < 0.005, e.name
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_clear.yaml
        tree: {detect_objects: {categories: [cup, tray], output: "{some}"}}
        """)
    status, fb, get, _ = _tick_once(spec, "table_clear.yaml")
    assert sorted(e.name for e in get("some")) == ["cup", "tray"]
    assert fb.startswith("found 2 [")


def test_detect_objects_min_count_fails_with_no_object(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_clear.yaml
        tree: {detect_objects: {categories: [mug, cup], output: "{x}", min_count: 2}}
        """)
    r = run_task(spec)
    assert r["exit_code"] == 1
    assert r["failure"]["reason"] == "NO_OBJECT"
    assert r["failure"]["message"] == "1 of at least 2 objects found [cup (cup)]"


def test_for_each_over_detected_objects_puts_both_in_the_tray():
    spec = bt_manip.load_task(TASKS / "tray_cup_and_box.yaml")
    r = run_task(spec, seed=0)
    assert r["exit_code"] == 0, r.get("failure")
    crit = r["criteria"][0]
    assert crit["ok"] and sorted(crit["value"]["inside"]) == ["box", "cup"]
    for name in ("cup", "box"):  # both moved from where they stood, and rest low (inside the tray)
        o = r["objects"][name]
        assert np.linalg.norm(np.array(o["position_m"][:2]) - np.array(o["initial_position_m"][:2])) > 0.1
        assert o["position_m"][1] < -0.15


def test_detect_object_target_from_a_list_of_names(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_clear.yaml
        blackboard: {names: [cup, bottle, mug]}
        tree:
          for_each:
            items: "{names}"
            item: "{name}"
            child: {detect_object: {target: "{name}", output: "{obj}"}}
        """)
    r = run_task(spec)
    assert r["exit_code"] == 1
    f = r["failure"]
    assert f["reason"] == "NO_OBJECT"
    assert f["message"].startswith("target {name} names 'mug': no such object in the scene; objects: bottle, box")
    # the first two were found: the for_each had reached the third item
    assert "item 3/3 failed" in str(r["final_tree"])


def test_target_key_holding_a_number_is_a_type_mismatch(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_clear.yaml
        blackboard: {items: [3]}
        tree:
          for_each: {items: "{items}", item: "{it}", child: {detect_object: {target: "{it}", output: "{o}"}}}
        """)
    r = run_task(spec)
    assert r["failure"]["reason"] == "TYPE_MISMATCH"
    assert r["failure"]["message"] == "target {it} holds 3 (int), not an object name or an ObjectEstimate"


def test_where_a_name_must_be_a_literal_the_message_says_why(tmp_path):
    with pytest.raises(TaskError) as e:
        _load(tmp_path, """\
            task: t
            scene: {SIM}/table_clear.yaml
            blackboard: {names: [cup]}
            tree:
              for_each:
                items: "{names}"
                item: "{name}"
                child:
                  sequence:
                    - detect_object: {target: "{nam}", output: "{obj}"}
                    - detect_object: {target: "{cup", output: "{obj}"}
            success:
              - object_lifted: {object: "{name}", min_height_m: 0.1}
            """)
    text = str(e.value)
    assert "detect_object.target: reads blackboard key '{nam}' that no earlier node writes (did you mean '{name}'?)" in text
    assert "no object '{cup' in the scene (did you mean 'cup'?)" in text
    assert "a blackboard key is written \"{name}\"" in text
    assert ("success[0].object_lifted.object: '{name}' is a blackboard key; a success criterion names the "
            "object itself") in text
    assert "judged on the scene's ground truth when the run is over" in text
