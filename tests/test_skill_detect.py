"""detect_object: camera perception on the real plant, measured against ground truth."""

from __future__ import annotations

import math
import textwrap

import pytest

import bt_manip
from bt_manip.perception.detector import detect_all
from bt_manip.plant.geometry import yaw_of
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task

from .conftest import SIM


@pytest.fixture(scope="module")
def estimates():
    """Estimates and ground truth on two seeds of the all-objects scene."""
    out = []
    for seed in (0, 9):
        with Plant(load_scene(SIM / "table_objects.yaml"), seed=seed) as plant:
            frame = plant.capture()
            assert plant.last_frame is frame and frame.rgb.shape == (240, 320, 3)
            for e in detect_all(frame):
                pos, orn = plant.true_pose(e.name)
                out.append((seed, e, pos, orn))
    return out


def test_fits_match_ground_truth(estimates):
    names = {e.name for _, e, _, _ in estimates}
    assert names == {"cup", "bottle", "box", "mug", "tray"}
    for seed, e, pos, orn in estimates:
        if e.shape == "container":
            continue
        err = math.hypot(e.position_m[0] - pos[0], e.position_m[1] - pos[1])
        assert err < 0.002, (seed, e.name, err)
        assert abs(e.support_z_m - 0.625) < 0.002
        if e.name == "cup":
            assert abs(e.size_m["radius_m"] - 0.035) < 0.002 and abs(e.size_m["height_m"] - 0.10) < 0.003
        if e.name == "bottle":
            assert abs(e.size_m["radius_m"] - 0.03) < 0.002 and abs(e.size_m["height_m"] - 0.22) < 0.003
        if e.name == "box":
            dims = sorted([e.size_m["x_m"], e.size_m["y_m"]])
            assert abs(dims[0] - 0.06) < 0.003 and abs(dims[1] - 0.12) < 0.004
            d = (e.yaw_rad - yaw_of(orn)) % (math.pi / 2)
            assert min(d, math.pi / 2 - d) < 0.03
        if e.name == "mug":
            assert abs(e.size_m["radius_m"] - 0.041) < 0.002
            d = math.atan2(math.sin(e.yaw_rad - yaw_of(orn)), math.cos(e.yaw_rad - yaw_of(orn)))
            assert abs(d) < 0.05  # handle direction from the points
            assert abs(e.features["handle_width_m"] - 0.011) < 0.004


def test_box_uncertainty_is_bounded_and_honest(estimates):
    # Every box in view is fitted with a finite uncertainty that covers its true error: the fit's
    # covariance is regularised and the top outline pins the sides the camera sees edge-on (on
    # seed 9 the box, in full view, once reported an unbounded 1.4 m here).
    for seed, e, pos, _ in estimates:
        if e.name != "box":
            continue
        err = math.hypot(e.position_m[0] - pos[0], e.position_m[1] - pos[1])
        assert e.uncertainty_m < 0.003, (seed, e.uncertainty_m)
        assert err < 3 * e.uncertainty_m, (seed, err, e.uncertainty_m)


def _truth_errors(scene: str, seeds, name: str | None = None):
    """(seed, estimate, horizontal error m, yaw error rad) of every non-container estimate."""
    out = []
    for seed in seeds:
        with Plant(load_scene(SIM / scene), seed=seed) as plant:
            for e in detect_all(plant.capture()):
                if e.shape == "container" or (name is not None and e.name != name):
                    continue
                pos, orn = plant.true_pose(e.name)
                d = e.yaw_rad - yaw_of(orn)
                out.append((seed, e, math.hypot(e.position_m[0] - pos[0], e.position_m[1] - pos[1]),
                            abs(math.atan2(math.sin(d), math.cos(d)))))
    return out


def test_mug_with_its_handle_toward_the_camera():
    # With the handle in front of the body, its roots used to pull the body fit toward it, more at
    # each round: table_objects seed 32 fitted the mug 21 mm off with a 62 mm radius (for 41) and a
    # 2.9 mm uncertainty; table_mug seed 72 was 7.9 mm off (1.4 mm uncertainty), its handle 0.14 rad.
    # Since objects are kept clear of fixed ones listed after them (the tray), table_objects seeds
    # lay out differently; seed 45 is now the one the old fit (before 37a3e08) got 10.2 mm off.
    for scene, seed in (("table_objects.yaml", 45), ("table_mug.yaml", 72)):
        [(_, e, err, yaw_err)] = _truth_errors(scene, [seed], "mug")
        assert err < 0.002 and abs(e.size_m["radius_m"] - 0.041) < 0.002, (scene, err, e.size_m)
        assert yaw_err < 0.05 and err < 3 * e.uncertainty_m, (scene, yaw_err, e.uncertainty_m)


def test_partly_hidden_cup_is_uncertain_not_confidently_wrong(write_task):
    # table_clear seed 3: half the cup's outline runs behind the bottle; its visible arc fits a 51 mm
    # radius for its 35 mm, 16 mm off. Its uncertainty must cover that, and detect_object refuses it.
    errs = {(s, e.name): (e, err) for s, e, err, _ in _truth_errors("table_clear.yaml", range(40))}
    e, err = errs[(3, "cup")]
    assert err > 0.01 and e.features["occluded_outline"] > 0.3
    assert e.uncertainty_m > err
    # Partly hidden but well fitted (seed 34, 40 % of the outline behind the bottle): still accepted.
    e34, err34 = errs[(34, "cup")]
    assert e34.features["occluded_outline"] > 0.3 and err34 < 0.001 and e34.uncertainty_m < 0.003
    # No confident wrong estimate on 40 seeds: every error within twice its uncertainty (or 2 mm).
    bad = [(k, round(err * 1000, 1), round(e.uncertainty_m * 1000, 1)) for k, (e, err) in errs.items()
           if err > max(0.002, 2 * e.uncertainty_m)]
    assert bad == []
    p = write_task(f"task: t\nscene: {SIM / 'table_clear.yaml'}\ntree:\n  detect_object: {{target: cup, output: \"{{cup}}\"}}\n")
    r = run_task(bt_manip.load_task(p), seed=3)
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "UNCERTAIN", r["failure"]
    assert r["failure"]["message"].startswith("cup: position uncertainty ")
    assert r["failure"]["message"].endswith("% of its outline behind a nearer object)"), r["failure"]["message"]


def _task(write_task, scene_text: str, tree: str):
    scene = write_task(scene_text, "scene.yaml")
    return write_task(f"task: t\nscene: {scene}\ntree:\n" + textwrap.indent(textwrap.dedent(tree), "  "), "t.yaml")


HIDDEN = """\
    scene: hidden
    objects:
      - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, position_m: [0.5, 0.0]}
      - {name: wall, category: object, shape: box, size_m: [0.05, 0.5, 0.6], mass_kg: 20, position_m: [0.7, 0.0]}
    """


def test_hidden_object_is_no_object(write_task):
    p = _task(write_task, HIDDEN, 'detect_object: {target: cup, output: "{cup}"}\n')
    r = run_task(bt_manip.load_task(p))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NO_OBJECT"
    assert "'cup': not in view" in r["failure"]["message"]


def test_class_search_skips_objects_in_the_tray(write_task):
    scene = """\
        scene: tray_only
        objects:
          - {name: tray, category: tray, shape: urdf, urdf: tray/traybox.urdf, scale: 0.5, fixed: true, footprint_m: 0.17, position_m: [0.45, -0.30]}
          - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, position_m: [0.45, -0.30]}
        """
    p = _task(write_task, scene, 'detect_object: {object_class: any, output: "{o}"}\n')
    r = run_task(bt_manip.load_task(p))
    assert r["failure"]["reason"] == "NO_OBJECT"
    assert "in containers: cup" in r["failure"]["message"]


def test_no_skill_reads_ground_truth(monkeypatch):
    """pick_cup succeeds while every call to true_pose from skills or perception raises."""
    import inspect

    real = Plant.true_pose

    def guarded(self, name):
        for f in inspect.stack()[1:6]:
            mod = f.frame.f_globals.get("__name__", "")
            if mod.startswith(("bt_manip.skills", "bt_manip.perception", "bt_manip.grasping")):
                raise AssertionError(f"{mod} read the ground-truth pose of {name}")
        return real(self, name)

    monkeypatch.setattr(Plant, "true_pose", guarded)
    r = run_task(bt_manip.load_task(SIM.parent / "tasks" / "pick_cup.yaml"), seed=1)
    assert r["exit_code"] == 0, r["failure"]


def test_scene_errors_have_positions(write_task):
    p = write_task("""\
        scene: bad
        camera: {vertical_fov_deg: 40, intrinsics: {fx_px: 300, fy_px: 300, cx_px: 160, cy_px: 120}}
        objects:
          - {name: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: [0.3, 0.1], position_m: [0.5, 0.0]}
          - {name: mug, shape: urdf, urdf: objects/nomug.urdf, footprint_m: 0.05, region: {x_m: [0.5, 1.4], y_m: [0, 0.1]}}
        """, "bad.yaml")
    from bt_manip.errors import TaskError

    with pytest.raises(TaskError) as ei:
        load_scene(p)
    msgs = [str(d) for d in ei.value.diagnostics]
    assert f"{p}:2:9: camera: give either 'vertical_fov_deg' or 'intrinsics', not both" in msgs
    assert any(m.startswith(f"{p}:4:75: objects[0].mass_kg: low 0.3 is above high 0.1") for m in msgs), msgs
    with pytest.raises(TaskError) as ei:
        load_scene(write_task("""\
            scene: bad2
            objects:
              - {name: mug, shape: urdf, urdf: objects/nomug.urdf, footprint_m: 0.05, region: {x_m: [0.5, 1.4], y_m: [0, 0.1]}}
            """, "bad2.yaml"))
    msgs = [str(d) for d in ei.value.diagnostics]
    assert any(":3:89: objects[0].region.x_m: object 'mug' (footprint radius 0.050 m) placed in [0.5, 1.4] "
               "would overhang the table" in m for m in msgs), msgs
    assert any(":3:36: objects[0].urdf: URDF file not found: objects/nomug.urdf" in m for m in msgs), msgs
