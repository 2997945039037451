"""Grasp preferences (kinds, handle side, width range, for_handover) and a mug handed over by
either handle grasp, on the real plant."""

from __future__ import annotations

import textwrap

import py_trees
import pytest

import bt_manip
from bt_manip.builder import build_tree, setup_tree
from bt_manip.errors import TaskError
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task
from bt_manip.skills.plan_grasp import handover_ahead_m, label_of

from .conftest import SIM, TASKS


def _load(tmp_path, text: str):
    p = tmp_path / "t.yaml"
    p.write_text(textwrap.dedent(text).replace("{SIM}", str(SIM)))
    return bt_manip.load_task(p)


def _plan(tmp_path, scene: str, target: str, extra: str, seed: int = 0):
    spec = _load(tmp_path, f"""\
        task: t
        scene: {{SIM}}/{scene}
        tree:
          sequence:
            - detect_object: {{target: {target}, output: "{{o}}"}}
            - plan_grasp: {{object: "{{o}}", output: "{{g}}"{extra}}}
        """)
    plant = Plant(load_scene(SIM / scene), seed=seed)
    try:
        tree = build_tree(spec)
        setup_tree(tree, plant)
        tree.tick()
        key = f"{tree.bt_run.namespace}/g"
        grasps = py_trees.blackboard.Blackboard.get(key) if py_trees.blackboard.Blackboard.exists(key) else None
        return tree.root.status.name, tree.root.children[1].feedback_message, grasps
    finally:
        plant.close()


def test_kinds_and_width_filter_the_ranked_list(tmp_path):
    # the bottle (r 0.03, 0.22 m tall) has top and side grasps
    status, _, all_g = _plan(tmp_path, "table_clear.yaml", "bottle", "")
    assert status == "SUCCESS" and {g.kind for g in all_g} == {"top", "side"}
    status, _, sides = _plan(tmp_path, "table_clear.yaml", "bottle", ", kinds: [side]")
    assert status == "SUCCESS" and sides and {g.kind for g in sides} == {"side"}
    assert len(sides) == sum(g.kind == "side" for g in all_g)
    status, _, some = _plan(tmp_path, "table_clear.yaml", "bottle", ", min_width_m: 0.0605, max_width_m: 0.07")
    assert status == "SUCCESS" and some and all(0.0605 <= g.width_m <= 0.07 for g in some)
    status, fb, none = _plan(tmp_path, "table_clear.yaml", "bottle", ", max_width_m: 0.03")
    assert status == "FAILURE" and none is None
    assert fb.startswith("NO_GRASP: bottle: none of the ") and "width 0.000-0.030 m left out" in fb
    status, fb, _ = _plan(tmp_path, "table_clear.yaml", "cup", ", kinds: [side, handle]")
    assert status == "FAILURE" and "kinds side, handle left out" in fb and "usable: top" in fb


def test_handle_side_and_for_handover_choose_the_body_ahead(tmp_path):
    # table_mug_handover seed 0: the planner's best is 'handle -' (the body behind the fingers)
    _, _, plain = _plan(tmp_path, "table_mug_handover.yaml", "mug", ", grip_force_n: 40, mass_kg: 1.0")
    assert label_of(plain[0]) == "handle -" and handover_ahead_m(plain[0]) < -0.05
    _, _, plus = _plan(tmp_path, "table_mug_handover.yaml", "mug", ", handle_side: '+', grip_force_n: 40")
    assert {label_of(g) for g in plus} == {"handle +"}
    _, fb, ho = _plan(tmp_path, "table_mug_handover.yaml", "mug", ", for_handover: true, grip_force_n: 40")
    assert label_of(ho[0]) == "handle +" and handover_ahead_m(ho[0]) > 0.05
    assert "body +0.0" in fb and "m ahead of the fingers" in fb


def test_handle_side_needs_handle_kinds(tmp_path):
    with pytest.raises(TaskError) as e:
        _load(tmp_path, """\
            task: t
            scene: {SIM}/table_mug.yaml
            tree:
              sequence:
                - detect_object: {target: mug, output: "{o}"}
                - plan_grasp: {object: "{o}", output: "{g}", kinds: [top], handle_side: "-", min_width_m: 0.05, max_width_m: 0.04}
            """)
    assert "handle_side selects handle grasps, but kinds leaves handle grasps out" in str(e.value) or \
        "min_width_m 0.05 m is above max_width_m 0.04 m" in str(e.value)


@pytest.mark.parametrize("seed, side", [(1, "handle -"), (2, "handle +")])
def test_mug_is_handed_over_by_either_handle_grasp(seed, side):
    """Seed 1 takes the 'handle -' grasp (the body behind the fingers): the hand is turned the other
    way round along the pull, body first; it e-stopped on the partner's hand 0.07 m from a finger
    before. Seed 2 takes 'handle +'."""
    spec = bt_manip.load_task(TASKS / "handover_mug.yaml")
    r = run_task(spec, seed=seed)
    assert r["exit_code"] == 0, r.get("failure")
    assert not r["safety"]["estop"]
    crit = r["criteria"][0]
    assert crit["ok"] and crit["value"]["caught"] and not crit["value"]["released_before_pull"]
    assert r["safety"]["peak_force_n"] < 40
    assert side in str(r["final_tree"])  # plan_grasp's feedback names the grasp taken first
