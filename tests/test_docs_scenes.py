"""docs/scenes.md stays true to the scene models, and `bt validate` checks scene files."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest
import yaml

from bt_manip import scene_docs
from bt_manip.errors import TaskError
from bt_manip.plant.scene import load_scene

from .conftest import ROOT, run_cli

DOC = ROOT / "docs" / "scenes.md"


def test_field_tables_are_what_the_models_make():
    text = DOC.read_text()
    assert text == scene_docs.render(text), \
        "docs/scenes.md is stale: run `python -m bt_manip.scene_docs` to regenerate its tables"
    assert sorted(scene_docs.blocks(text)) == sorted([*scene_docs.SECTIONS, "categories"])


def test_every_scene_field_is_described_and_documented():
    for model, fields in scene_docs.SECTIONS.values():
        for f in fields if fields is not None else model.model_fields:
            assert model.model_fields[f].description, f"{model.__name__}.{f} has no description"
    # Every field of every scene model appears in some table.
    from bt_manip.plant import scene as sc

    shown = {(m, f) for m, fs in scene_docs.SECTIONS.values() for f in (fs or m.model_fields)}
    for model in (sc.CylinderObject, sc.BoxObject, sc.UrdfObject):
        for f in model.model_fields:
            assert (model, f) in shown or (sc.ObjectBase, f) in shown, f"{model.__name__}.{f} is not in docs"


def test_doc_links_and_quoted_validate_output():
    assert "docs/scenes.md" in (ROOT / "README.md").read_text()
    scene_row = next(line for line in (ROOT / "docs" / "tutorial.md").read_text().splitlines()
                     if line.startswith("| `scene` |"))
    assert "scenes.md" in scene_row
    text = DOC.read_text()
    quoted = text.split("    $ bt validate sim/table_clear.yaml\n", 1)[1].split("\n", 1)[0].strip()
    r = run_cli("validate", "sim/table_clear.yaml")
    assert r.returncode == 0, r.stderr
    assert quoted == r.stdout.strip()


def _examples() -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in re.finditer(r"```yaml\n# (.*?)\n(.*?)```", DOC.read_text(), re.S)]


def test_examples_are_taken_from_the_shipped_scenes():
    shipped = [(src, body) for src, body in _examples() if src.startswith("from sim/")]
    assert {s for s, _ in shipped} >= {"from sim/table_cup.yaml", "from sim/table_mug.yaml",
                                       "from sim/table_cup_handover.yaml", "from sim/table_cup_obstacle.yaml",
                                       "from sim/table_cup_human_approach.yaml"}
    for src, body in shipped:
        lines = {line.strip() for line in (ROOT / src[len("from "):]).read_text().splitlines()}
        for line in body.splitlines():
            content = line.split("  #", 1)[0].strip()
            assert not content or content in lines, f"{src}: '{content}' is not in the file"
        yaml.safe_load(body)  # each example is valid YAML as shown


def test_complete_example_scene_loads(tmp_path):
    body = next(b for s, b in _examples() if s.startswith("a complete scene"))
    f = tmp_path / "scene.yaml"
    f.write_text(body)
    spec = load_scene(f).spec
    assert [(o.name, o.perceived) for o in spec.objects] == [("cup", True), ("block", False)]
    assert spec.camera.intrinsics_px() == (580.0, 580.0, 319.5, 239.5)
    assert spec.physics.solver_iterations == 80


# -- the ranges the docs state that validators (not field constraints) enforce -------------------

BASE = {
    "scene": "probe",
    "camera": {},
    "table": {},
    "objects": [
        {"name": "cup", "shape": "cylinder", "radius_m": 0.035, "height_m": 0.1, "mass_kg": 0.2,
         "region": {"x_m": [0.45, 0.6], "y_m": [-0.1, 0.1]}},
        {"name": "box", "shape": "box", "size_m": [0.1, 0.05, 0.05], "mass_kg": 0.2, "position_m": [0.5, 0.3]},
        {"name": "tray", "shape": "urdf", "urdf": "tray/traybox.urdf", "footprint_m": 0.2, "scale": 0.5,
         "fixed": True, "position_m": [0.45, -0.28]},
    ],
    "handover_partner": {"rest_position_m": [0.45, -1.15, 0.95], "pull_direction": [0, -1, 0]},
    "humans": [{"name": "visitor", "start_m": [1.7, -1.7], "path": [{"wait_s": 1.0}]}],
    "obstacles": [{"name": "bar", "center_m": [0.5, 0, 0.9], "size_m": [0.1, 0.8, 0.03]}],
}

#: (model, field) -> (path to set, values accepted, values refused).
PROBES = {
    ("ObjectBase", "friction"): (("objects", 0, "friction"), [5.0, [0.1, 5.0]], [5.01, 0.0, [1.2, 0.8]]),
    ("ObjectBase", "yaw_rad"): (("objects", 0, "yaw_rad"), [[-6.2832, 6.2832], 1.0], [[1.0, 0.0], 7.0, [-7.0, 0.0]]),
    ("ObjectBase", "name"): (("objects", 1, "name"), ["box_2"], ["cup", "2box", "a-b"]),
    ("ObjectBase", "region"): (("objects", 1, "region"), [], [{"x_m": [0.4, 0.5], "y_m": [0.2, 0.3]}]),
    ("ObjectBase", "position_m"): (("objects", 1, "position_m"), [[0.5, 0.44]], [[0.5, 0.47], [1.3, 0.0], None]),
    ("Region", "x_m"): (("objects", 0, "region", "x_m"), [[0.5, 0.5], [-0.215, 1.215]], [[0.6, 0.5], [-0.25, 0.5]]),
    ("Region", "y_m"): (("objects", 0, "region", "y_m"), [[0.0, 0.0], [-0.465, 0.2]], [[0.1, 0.0], [0.2, 0.48]]),
    ("CylinderObject", "mass_kg"): (("objects", 0, "mass_kg"), [20.0, [0.01, 20.0]], [20.01, 0.0, [0.3, 0.2]]),
    ("BoxObject", "mass_kg"): (("objects", 1, "mass_kg"), [20.0], [20.01, 0.0, [0.3, 0.2]]),
    ("BoxObject", "size_m"): (("objects", 1, "size_m"), [[0.006, 0.05, 0.6]], [[0.005, 0.05, 0.05],
                                                                                [0.1, 0.05, 0.61]]),
    ("UrdfObject", "mass_kg"): (("objects", 2, "mass_kg"), [20.0, [1.0, 2.0]], [20.01, 0.0]),
    ("UrdfObject", "urdf"): (("objects", 2, "urdf"), ["objects/mug.urdf"], ["no/such.urdf"]),
    ("TableSpec", "urdf"): (("table", "urdf"), ["table/table.urdf"], ["no/table.urdf"]),
    ("HandoverPartnerSpec", "delay_s"): (("handover_partner", "delay_s"), [0.0, 30.0, [0.0, 30.0]],
                                         [30.01, -0.01, [1.0, 0.5]]),
    ("HandoverPartnerSpec", "pull_force_n"): (("handover_partner", "pull_force_n"), [100.0, [0.1, 100.0]],
                                              [0.0, 100.1, [20.0, 8.0]]),
    ("HandoverPartnerSpec", "ramp_s"): (("handover_partner", "ramp_s"), [10.0, [0.01, 10.0]], [0.0, 10.1, [0.6, 0.1]]),
    ("HandoverPartnerSpec", "pull_direction"): (("handover_partner", "pull_direction"), [[0, 0, 1]], [[0, 0, 0]]),
    ("HandoverPartnerSpec", "rest_position_m"): (("handover_partner", "rest_position_m"), [[0.45, -1.15, 0.625]],
                                                 [[0.45, -1.15, 0.62]]),
    ("PathStep", "wait_s"): (("humans", 0, "path", 0, "wait_s"), [0.0, [0.0, 0.0], 3600.0],
                             [-0.1, [-0.1, 1.0], [1.0, 0.5], 3600.1]),
    ("PathStep", "hold_s"): (("humans", 0, "path", 0, "hold_s"), [0.0, [0.0, 1.0]], [-0.1, [-0.1, 1.0], [1.0, 0.5]]),
    ("ObstacleSpec", "size_m"): (("obstacles", 0, "size_m"), [[0.01, 0.01, 0.01], [5.0, 0.1, 0.1]],
                                 [[0.1, 0.0, 0.1], [5.01, 0.1, 0.1]]),
    ("CameraSpec", "far_m"): (("camera", "far_m"), [0.11, 50.0], [0.1, 50.1, 0.4]),
    ("CameraSpec", "vertical_fov_deg"): (("camera", "vertical_fov_deg"), [149.0], [150.0, 5.0]),
    ("CameraSpec", "target_m"): (("camera", "target_m"), [[0.5, 0.0, 0.6]], [[0.95, 0.0, 1.45]]),
    ("CameraSpec", "up"): (("camera", "up"), [[1.0, 0.0, 0.0]], [[0.5, 0.0, 0.82]]),
    ("OperatorSpec", "acknowledge_estop_at_s"): (("operator",), [{"acknowledge_estop_at_s": [0.0, 36000.0]}],
                                                 [{"acknowledge_estop_at_s": [-0.1]},
                                                  {"acknowledge_estop_at_s": [36000.1]},
                                                  {"acknowledge_estop_at_s": [math.nan]}]),
}


def _with(path: tuple, value) -> dict:
    data = copy.deepcopy(BASE)
    cur = data
    for part in path[:-1]:
        cur = cur[part]
    if value is None:
        cur.pop(path[-1], None)
    else:
        cur[path[-1]] = value
    if path == ("camera", "far_m") and value == 0.4:
        data["camera"]["near_m"] = 0.5  # far below near
    return data


def _load(tmp_path: Path, data: dict):
    f = tmp_path / "scene.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_scene(f)


def test_probes_cover_the_validator_ranges():
    assert set(PROBES) == set(scene_docs.VALIDATOR_RANGES)


def test_base_scene_is_valid(tmp_path):
    assert [o.name for o in _load(tmp_path, BASE).spec.objects] == ["cup", "box", "tray"]


@pytest.mark.parametrize("key", list(PROBES), ids=lambda k: ".".join(k))
def test_validator_range_holds_at_its_bounds(tmp_path, key):
    path, good, bad = PROBES[key]
    for v in good:
        _load(tmp_path, _with(path, v))
    for v in bad:
        with pytest.raises(TaskError):
            _load(tmp_path, _with(path, v))
    # An intrinsics block together with a field of view is refused too.
    if key == ("CameraSpec", "vertical_fov_deg"):
        data = _with(path, 60.0)
        data["camera"]["intrinsics"] = {"fx_px": 300.0, "fy_px": 300.0, "cx_px": 160.0, "cy_px": 120.0}
        with pytest.raises(TaskError, match="either 'vertical_fov_deg' or 'intrinsics'"):
            _load(tmp_path, data)


# -- bt validate on scene files -------------------------------------------------------------------

def test_validate_lists_a_scenes_names():
    r = run_cli("validate", "sim/table_cup.yaml", "sim/table_cup_handover.yaml", "sim/table_cup_push.yaml",
                "sim/table_cup_obstacle.yaml", "tasks/pick_cup.yaml")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [
        "ok: sim/table_cup.yaml (scene table_cup: objects cup; camera 320x240; humans -; handover partner -)",
        "ok: sim/table_cup_handover.yaml (scene table_cup_handover: objects cup; camera 320x240; humans -; "
        "handover partner take)",
        "ok: sim/table_cup_push.yaml (scene table_cup_push: objects cup; camera 320x240; humans pusher; "
        "handover partner -)",
        "ok: sim/table_cup_obstacle.yaml (scene table_cup_obstacle: objects cup; camera 320x240; humans -; "
        "handover partner -; obstacles bar)",
        "ok: tasks/pick_cup.yaml (pick_cup: 6 nodes)",
    ]


def test_validate_marks_objects_the_camera_does_not_report(tmp_path):
    data = _with(("objects", 1, "perceived"), False)
    data["camera"] = {"width_px": 640, "height_px": 480}
    f = tmp_path / "hidden.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    r = run_cli("validate", str(f))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == (f"ok: {f} (scene probe: objects cup, box (not perceived), tray; camera 640x480; "
                                "humans visitor; handover partner take; obstacles bar)")


def test_validate_reports_a_bad_scene_at_its_positions(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(
        "scene: bad\n"
        "objects:\n"
        "  - {name: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2,\n"
        "     region: {x_m: [0.45, 1.3], y_m: [-0.1, 0.1]}}\n"
        "  - {name: box, shape: box, size_m: [0.1, 0.1, 0.1], mass_kg: 0.2, positon_m: [0.5, 0.2]}\n"
        "camera: {width_px: 10}\n")
    r = run_cli("validate", str(f), "sim/table_cup.yaml")
    assert r.returncode == 2
    errors = r.stderr.splitlines()
    assert errors[-1] == "1 of 2 files are invalid"
    assert errors[:-1] == [
        f"error: {f}:5:68: objects[1].positon_m: unknown key 'positon_m' (did you mean 'position_m'?)",
        f"error: {f}:6:20: camera.width_px: must be >= 32 (got 10)",
    ], r.stderr
    assert r.stdout.startswith("ok: sim/table_cup.yaml")
    # Fixed, the whole-scene checks speak: the region overhangs the table.
    f.write_text(f.read_text().replace("positon_m", "position_m").replace("width_px: 10", "width_px: 64"))
    r = run_cli("validate", str(f))
    assert r.returncode == 2
    assert r.stderr.splitlines()[0] == (
        f"error: {f}:4:20: objects[0].region.x_m: object 'cup' (footprint radius 0.035 m) placed in "
        "[0.45, 1.3] would overhang the table, whose top spans [-0.250, 1.250]")


def test_range_errors_point_at_their_field_and_all_are_reported(write_task):
    """Range checks that need only their own field report that field's line:col, and every bad
    field of one object is reported (not only the first)."""
    p = write_task("""\
        scene: bad
        objects:
          - name: cup
            shape: cylinder
            radius_m: 0.035
            height_m: 0.1
            mass_kg: [0.3, 0.1]
            friction: 7
            position_m: [0.5, 0.0]
          - name: box
            shape: box
            size_m: [0.05, 0.05, 0.9]
            mass_kg: -1
            yaw_rad: [1, 0]
            position_m: [0.5, 0.2]
        obstacles:
          - {name: wall, size_m: [0.1, 0, 0.2], center_m: [0.4, 0.3, 0.7]}
        handover_partner:
          rest_position_m: [0.5, 0.6, 0.9]
          pull_direction: [0, 0, 0]
          pull_force_n: [20, 8]
        humans:
          - name: ann
            start_m: [1.5, 0.0]
            path:
              - {wait_s: -1}
              - {reach: tcp, hold_s: [2, 1]}
        """, "bad.yaml")
    with pytest.raises(TaskError) as ei:
        load_scene(p)
    msgs = [str(d) for d in ei.value.diagnostics]
    expected = [
        f"{p}:7:14: objects[0].mass_kg: low 0.3 is above high 0.1",
        f"{p}:8:15: objects[0].friction: must be in (0.0, 5.0] (got 7.0)",
        f"{p}:12:13: objects[1].size_m: every extent must be in (0.005, 0.6] m (got [0.05, 0.05, 0.9])",
        f"{p}:13:14: objects[1].mass_kg: must be in (0.0, 20.0] (got -1.0)",
        f"{p}:14:14: objects[1].yaw_rad: low 1.0 is above high 0.0",
        f"{p}:17:26: obstacles[0].size_m: every size must be in (0, 5] m (got [0.1, 0.0, 0.2])",
        f"{p}:20:19: handover_partner.pull_direction: must not be the zero vector",
        f"{p}:21:17: handover_partner.pull_force_n: low 20.0 is above high 8.0",
        f"{p}:26:18: humans[0].path[0].wait_s: must be in [0, 3600] s (got -1.0)",
        f"{p}:27:30: humans[0].path[1].hold_s: range [2.0, 1.0] must have 0 <= low <= high <= 3600 s",
    ]
    for e in expected:
        assert any(m.startswith(e) for m in msgs), (e, msgs)
    assert len(msgs) == len(expected), msgs


CUP_AT = "{name: %s, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, position_m: [%s, %s]}"
BOX_AT = ("{name: %s, shape: box, size_m: [0.1, 0.04, 0.1], mass_kg: 0.2, yaw_rad: %s, "
          "position_m: [%s, %s]}")


@pytest.mark.parametrize("objects, overlap", [
    ([CUP_AT % ("a", 0.5, 0.0), CUP_AT % ("b", 0.56, 0.0)], "by 10 mm"),  # 70 mm apart needed
    ([CUP_AT % ("a", 0.5, 0.0), CUP_AT % ("b", 0.5, 0.07)], None),  # touching
    # A box 100 x 40 mm: along its long side a cup 8 cm off the centre cuts 25 mm into it ...
    ([BOX_AT % ("a", 0.0, 0.5, 0.0), CUP_AT % ("b", 0.58, 0.0)], "by 5 mm"),
    # ... across it, 8 cm is clear (20 mm half width + 35 mm); turned 90 deg it overlaps.
    ([BOX_AT % ("a", 0.0, 0.5, 0.0), CUP_AT % ("b", 0.5, 0.08)], None),
    ([BOX_AT % ("a", 1.5708, 0.5, 0.0), CUP_AT % ("b", 0.5, 0.08)], "by 5 mm"),
    # Two boxes side by side along y, 45 mm apart (40 mm wide): clear; turned 45 deg one cuts in.
    ([BOX_AT % ("a", 0.0, 0.5, 0.0), BOX_AT % ("b", 0.0, 0.5, 0.045)], None),
    ([BOX_AT % ("a", 0.0, 0.5, 0.0), BOX_AT % ("b", 0.7854, 0.5, 0.045)], "by 2"),
])
def test_fixed_objects_must_not_overlap(write_task, objects, overlap):
    p = write_task("scene: s\nobjects:\n" + "".join(f"  - {o}\n" for o in objects), "s.yaml")
    if overlap is None:
        load_scene(p)
        return
    with pytest.raises(TaskError) as ei:
        load_scene(p)
    [msg] = [str(d) for d in ei.value.diagnostics]
    assert msg.startswith(f"{p}:4:") and "objects[1].position_m: object 'b' at" in msg, msg
    assert "overlaps object 'a' at" in msg and overlap in msg and "move one of them" in msg, msg


def test_crowded_region_is_a_scene_error_with_its_position(write_task):
    """A region too small for its objects: exit 2 with the region's line:col and the seed, when the
    episode is built (it depends on the seed), not an internal error; and an object drawn in a
    region keeps clear of a fixed object listed after it (it did not look at later ones). A layout
    that leaves no room for an object is drawn again: table_objects seeds 104 and 238 failed to build
    (the mug found no room next to the cup, bottle and box)."""
    scene = write_task("""\
        scene: crowd
        objects:
          - {name: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, region: {x_m: [0.5, 0.52], y_m: [0.0, 0.02]}}
          - {name: cup2, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, region: {x_m: [0.5, 0.52], y_m: [0.0, 0.02]}}
        """, "crowd.yaml")
    task = write_task("""\
        task: t
        scene: crowd.yaml
        tree:
          detect_object: {target: cup, output: "{cup}"}
        """, "t.yaml")
    r = run_cli("run", str(task), "--no-log", "--seed", "3")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert (f"{scene}:4:89: objects[1].region: seed 3: no place for object 'cup2' (footprint radius 0.035 m) "
            "in its region, 0.03 m clear of the others ('cup'), in 20 layouts of the scene") in r.stderr, r.stderr
    assert "internal error" not in r.stderr
    from bt_manip.plant.plant import Plant

    before_fixed = write_task("""\
        scene: s
        objects:
          - {name: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, region: {x_m: [0.4, 0.6], y_m: [-0.1, 0.1]}}
          - {name: can, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, position_m: [0.5, 0.0]}
        """, "s.yaml")
    for seed in range(20):
        with Plant(load_scene(before_fixed), seed=seed) as plant:
            (cx, cy, _), (kx, ky, _) = plant.true_pose("cup")[0], plant.true_pose("can")[0]
            assert math.hypot(cx - kx, cy - ky) >= 0.07 + 0.03 - 1e-3, (seed, cx, cy, kx, ky)
    for seed in (104, 238):
        with Plant(load_scene(ROOT / "sim" / "table_objects.yaml"), seed=seed) as plant:
            xy = {n: plant.true_pose(n)[0][:2] for n in plant.objects}
            assert len(xy) == 5
            r = {o.name: o.footprint_radius_m() for o in plant.spec.objects}
            for a in xy:
                for b in xy:
                    if a < b:
                        assert math.dist(xy[a], xy[b]) >= r[a] + r[b] + 0.03 - 1e-9, (seed, a, b)


def test_an_object_may_stand_in_a_fixed_tray(write_task):
    load_scene(write_task("""\
        scene: s
        objects:
          - {name: tray, category: tray, shape: urdf, urdf: tray/traybox.urdf, scale: 0.5, fixed: true, footprint_m: 0.17, position_m: [0.45, -0.30]}
          - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, position_m: [0.45, -0.30]}
        """, "s.yaml"))


@pytest.mark.parametrize("table, field, col, message", [
    ("{top_height_m: 0.70}", "top_height_m", 23, "its top is at z 0.625 m, the scene's top_height_m is 0.7"),
    ("{size_m: [2.0, 1.0]}", "size_m", 17, "its top spans x [-0.250, 1.250], y [-0.500, 0.500] m, smaller than the scene's "
                             "size_m [2.0, 1.0] around position_m (0.5, 0.0)"),
])
def test_table_block_must_match_its_urdf(write_task, table, field, col, message):
    """Objects are placed on, and perceived against, the declared table top: a table block that
    disagrees with its URDF is an exit-2 error at table.urdf when the plant is built."""
    write_task(f"scene: s\ntable: {table}\nobjects:\n  - {CUP_AT % ('cup', 0.5, 0.0)}\n", "s.yaml")
    task = write_task('task: t\nscene: s.yaml\ntree:\n  detect_object: {target: cup, output: "{cup}"}\n', "t.yaml")
    r = run_cli("run", str(task), "--no-log")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert f"s.yaml:2:{col}: table.{field}: the table URDF table/table.urdf does not match the table block: " in r.stderr, r.stderr
    assert message in r.stderr and "set top_height_m and size_m to the URDF's" in r.stderr
    assert "Traceback" not in r.stderr
