"""plan_place on top of a detected object and on a free spot of the table, the object_on criterion
and object_at's yaw tolerance; stacking three boxes with no positions typed in, on the real plant."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.criteria import ObjectAtSpec, object_at, yaw_error
from bt_manip.errors import TaskError
from bt_manip.plant.geometry import quat_to_matrix
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task

from .conftest import SIM, TASKS


def _load(tmp_path, text: str):
    p = tmp_path / "t.yaml"
    p.write_text(textwrap.dedent(text).replace("{SIM}", str(SIM)))
    return bt_manip.load_task(p)


class _FinalPoses:
    """Ground-truth poses and sizes at the end of the run (for the assertions only)."""

    def on_start(self, run):
        pass

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        self.poses = {n: run.plant.true_pose(n) for n in run.plant.objects}


def _long_side_yaw(orn, size) -> float:
    R = quat_to_matrix(orn)
    ax = R[:, 0] if size[0] >= size[1] else R[:, 1]
    return math.atan2(ax[1], ax[0])


@pytest.mark.parametrize("seed", [0, 1])
def test_stack_three_boxes_with_no_positions_typed_in(seed):
    spec = bt_manip.load_task(TASKS / "stack_boxes.yaml")
    obs = _FinalPoses()
    r = run_task(spec, seed=seed, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    sizes = {"base": (0.14, 0.09, 0.05), "middle": (0.10, 0.06, 0.05), "top": (0.07, 0.05, 0.045)}
    z = {n: obs.poses[n][0][2] for n in sizes}
    # each box's centre at the one below's top plus half its own height (within 3 mm)
    assert z["middle"] == pytest.approx(0.625 + 0.05 + 0.025, abs=0.003)
    assert z["top"] == pytest.approx(0.625 + 0.10 + 0.0225, abs=0.003)
    for upper, lower in (("middle", "base"), ("top", "middle")):
        d = np.linalg.norm(np.array(obs.poses[upper][0][:2]) - np.array(obs.poses[lower][0][:2]))
        assert d < 0.01, (upper, d)  # centred on the one below within 1 cm
        # long sides aligned (a box's yaw modulo a half turn)
        err = yaw_error(_long_side_yaw(obs.poses[upper][1], sizes[upper]),
                        _long_side_yaw(obs.poses[lower][1], sizes[lower]), math.pi)
        assert err < 0.1, (upper, err)
    assert [c["ok"] for c in r["criteria"]] == [True, True]
    assert r["safety"]["peak_force_n"] < 30


def test_object_on_fails_for_boxes_side_by_side():
    from bt_manip.criteria import ObjectOnSpec, object_on

    plant = Plant(load_scene(SIM / "table_boxes.yaml"), seed=0)
    try:
        plant.step(120)
        ok, got = object_on(ObjectOnSpec(object="middle", support="base"), plant)
    finally:
        plant.close()
    assert not ok and got["touching"] is False and got["over_top_face"] is False
    assert got["gap_m"] == pytest.approx(-0.05, abs=0.002)  # both stand on the table


def test_object_at_yaw_is_judged_by_symmetry():
    plant = Plant(load_scene(SIM / "table_boxes.yaml"), seed=0)
    try:
        plant.step(60)
        pos, orn = plant.true_pose("middle")
        R = quat_to_matrix(orn)
        yaw = math.atan2(R[1, 0], R[0, 0])
        xy = (float(pos[0]), float(pos[1]))
        same = object_at(ObjectAtSpec(object="middle", position_m=xy, yaw_rad=yaw), plant)
        half = object_at(ObjectAtSpec(object="middle", position_m=xy, yaw_rad=yaw + math.pi), plant)
        quarter = object_at(ObjectAtSpec(object="middle", position_m=xy, yaw_rad=yaw + math.pi / 2), plant)
    finally:
        plant.close()
    assert same[0] and same[1]["yaw_error_rad"] < 1e-3 and same[1]["symmetry"] == "half turn"
    assert half[0]  # a box turned a half turn looks the same
    assert not quarter[0] and quarter[1]["yaw_error_rad"] > 1.4
    assert yaw_error(1.0, 2.5, None) == 0.0  # a cylinder: any yaw


def test_plan_place_on_a_free_spot_of_the_table(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_clear.yaml
        tree:
          sequence:
            - detect_object: {target: cup, output: "{cup}"}
            - plan_grasp:    {object: "{cup}", output: "{grasps}"}
            - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
            - close_gripper: {max_force_n: 20}
            - lift:          {height_m: 0.05}
            - plan_place:    {table_region: {x_m: [0.40, 0.62], y_m: [0.0, 0.34]}, object: "{cup}", grasp: "{grasp}", output: "{spot}"}
            - transport:     {grasp: "{grasp}", target: "{spot}"}
            - place:         {grasp: "{grasp}", target: "{spot}"}
            - retreat:       {distance_m: 0.10}
        """)
    obs = _FinalPoses()
    r = run_task(spec, seed=2, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    cup = np.array(obs.poses["cup"][0])
    assert 0.40 - 0.01 <= cup[0] <= 0.62 + 0.01 and -0.01 <= cup[1] <= 0.35
    assert cup[2] == pytest.approx(0.625 + 0.05, abs=0.003)  # standing on the table
    start = np.array(r["objects"]["cup"]["initial_position_m"])
    assert np.linalg.norm(cup[:2] - start[:2]) > 0.02  # it moved: its old spot was not free (the fingers)
    # clear of the others: the bottle (r 0.03) and the box (half diagonal 0.067) with the fingers' room
    for other, reach in (("bottle", 0.035 + 0.03), ("box", 0.035 + 0.067)):
        d = np.linalg.norm(cup[:2] - np.array(obs.poses[other][0][:2]))
        assert d > reach, (other, d)


def test_a_box_as_container_is_refused_with_the_way_to_stack(tmp_path):
    with pytest.raises(TaskError) as e:
        _load(tmp_path, """\
            task: t
            scene: {SIM}/table_boxes.yaml
            tree:
              sequence:
                - detect_object: {target: middle, output: "{obj}"}
                - plan_grasp: {object: "{obj}", output: "{grasps}"}
                - approach: {grasp: "{grasps}", chosen: "{grasp}"}
                - plan_place: {container: base, object: "{obj}", grasp: "{grasp}", output: "{spot}"}
                - plan_place: {support: base, container: base, object: "{obj}", grasp: "{grasp}", output: "{spot}"}
            """)
    text = str(e.value)
    assert "plan_place.container: 'base' is a box, not a container (a tray): to put the object on top of it, write support: base" in text
    assert "give exactly one of 'container' (into a tray), 'support' (on top of an object) or 'table_region'" in text
