"""Objects no hand-made model describes: scene formats, model-free perception, cloud grasps.

Every test runs the real plant; estimates are compared with the simulator's true poses and
bounding boxes here (tests may read them, skills may not), and picks are judged by the lift.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pybullet as p
import pytest

from bt_manip.perception.detector import detect_all
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task
from bt_manip.spec.loader import load_task


def _scene(tmp_path, objects: str, name: str = "s.yaml"):
    f = tmp_path / name
    f.write_text("scene: t\nobjects:\n" + textwrap.indent(textwrap.dedent(objects), "  "))
    return f


def _pick(tmp_path, scene, target: str, seed: int = 0, max_unc: float = 0.01) -> dict:
    t = tmp_path / f"pick_{target}.yaml"
    t.write_text(textwrap.dedent(f"""\
        task: pick_{target}
        scene: {scene}
        safety: {{max_force_n: 40}}
        tree:
          sequence:
            - detect_object: {{target: {target}, output: "{{obj}}", max_uncertainty_m: {max_unc}}}
            - plan_grasp:    {{object: "{{obj}}", output: "{{grasps}}"}}
            - approach:      {{grasp: "{{grasps}}", standoff_m: 0.10}}
            - close_gripper: {{max_force_n: 20}}
            - lift:          {{height_m: 0.10}}
        success:
          - object_lifted: {{object: {target}, min_height_m: 0.08}}
        """))
    return run_task(load_task(t), seed=seed)


def _lifted(rep: dict) -> bool:
    return rep["exit_code"] == 0 and rep["success"]


def _aabb(plant: Plant, name: str) -> tuple[np.ndarray, np.ndarray]:
    b = plant.objects[name].body
    boxes = [p.getAABB(b, j, physicsClientId=plant.client) for j in range(-1, p.getNumJoints(b, physicsClientId=plant.client))]
    lo = np.array([min(x[0][k] for x in boxes) for k in range(3)]) + 0.001
    hi = np.array([max(x[1][k] for x in boxes) for k in range(3)]) - 0.001
    return lo, hi


def _estimate(plant: Plant, name: str):
    return next(e for e in detect_all(plant.capture()) if e.name == name)


def _footprint_points(plant: Plant, name: str, step_m: float = 0.002) -> np.ndarray:
    """The object's true footprint: where vertical rays on a 2 mm grid over its AABB hit it."""
    lo, hi = _aabb(plant, name)
    xs, ys = np.arange(lo[0], hi[0], step_m), np.arange(lo[1], hi[1], step_m)
    gx, gy = (a.ravel() for a in np.meshgrid(xs, ys))
    top, bottom = hi[2] + 0.05, plant.table_top_z - 0.01
    body = plant.objects[name].body
    hits = []
    for i in range(0, len(gx), 4000):  # pybullet's batch limit
        fr = [(x, y, top) for x, y in zip(gx[i:i + 4000], gy[i:i + 4000])]
        to = [(x, y, bottom) for x, y in zip(gx[i:i + 4000], gy[i:i + 4000])]
        for r, (x, y, _) in zip(p.rayTestBatch(fr, to, physicsClientId=plant.client), fr):
            if r[0] == body:
                hits.append((x, y))
    return np.array(hits)


def _outside_m(est, xy: np.ndarray) -> float:
    """Largest distance (m) by which a point of ``xy`` lies outside the estimate's oriented box
    (negative: all inside)."""
    c, s = math.cos(est.yaw_rad), math.sin(est.yaw_rad)
    dx, dy = xy[:, 0] - est.position_m[0], xy[:, 1] - est.position_m[1]
    u, v = c * dx + s * dy, -s * dx + c * dy
    return float(np.max(np.maximum(np.abs(u) - est.size_m["x_m"] / 2, np.abs(v) - est.size_m["y_m"] / 2)))


CUBE = """\
- name: cube
  category: box
  shape: box
  size_m: [0.05, 0.05, 0.05]
  mass_kg: 0.1
  yaw_rad: [-3.14159, 3.14159]
  region: {x_m: [0.45, 0.6], y_m: [-0.1, 0.1]}
"""


def test_fully_visible_cube_is_certain(tmp_path):
    # Seed 2 turns the cube so that one side is seen edge-on: the surface points alone left its
    # width free (a singular fit, reported as 1.41e3 mm); the top outline pins it.
    scene = load_scene(_scene(tmp_path, CUBE))
    for seed in (0, 2):
        with Plant(scene, seed=seed) as plant:
            e = _estimate(plant, "cube")
            pos, _ = plant.true_pose("cube")
            err = math.hypot(e.position_m[0] - pos[0], e.position_m[1] - pos[1])
            assert e.shape == "box" and e.uncertainty_m < 0.002, (seed, e.uncertainty_m)
            assert err < 0.002, (seed, err)
            assert abs(e.size_m["x_m"] - 0.05) < 0.002 and abs(e.size_m["y_m"] - 0.05) < 0.002
            assert -math.pi / 2 <= e.yaw_rad < math.pi / 2  # x the long side, yaw modulo pi


def test_box_axes_put_x_on_the_long_side(tmp_path):
    scene = load_scene(_scene(tmp_path, """\
        - name: bar
          shape: box
          size_m: [0.05, 0.12, 0.04]
          mass_kg: 0.1
          yaw_rad: 0.3
          position_m: [0.5, 0.0]
        """))
    with Plant(scene, seed=0) as plant:
        e = _estimate(plant, "bar")
    assert abs(e.size_m["x_m"] - 0.12) < 0.003 and abs(e.size_m["y_m"] - 0.05) < 0.003
    # The box's 0.12 m side is its y axis at yaw 0.3: the long side points at 0.3 + pi/2 (mod pi).
    d = (e.yaw_rad - (0.3 + math.pi / 2)) % math.pi
    assert min(d, math.pi - d) < 0.03


def test_sphere_model_and_pick(tmp_path):
    f = _scene(tmp_path, """\
        - name: ball
          shape: sphere
          radius_m: 0.03
          mass_kg: 0.1
          region: {x_m: [0.45, 0.6], y_m: [-0.15, 0.15]}
        """)
    with Plant(load_scene(f), seed=0) as plant:
        e = _estimate(plant, "ball")
        pos, _ = plant.true_pose("ball")
    assert e.shape == "sphere" and e.category == "ball"
    assert abs(e.size_m["radius_m"] - 0.03) < 0.0015
    assert math.hypot(e.position_m[0] - pos[0], e.position_m[1] - pos[1]) < 0.002
    assert abs(e.position_m[2] - pos[2]) < 0.002
    rep = _pick(tmp_path, f, "ball", seed=0)
    assert _lifted(rep), rep["failure"]


def test_mesh_object_bound_and_pick(tmp_path):
    f = _scene(tmp_path, """\
        - name: duck
          shape: mesh
          mesh: duck_vhacd.obj
          scale: 0.045
          footprint_m: 0.05
          mass_kg: 0.1
          roll_rad: 1.5708
          yaw_rad: [-3.14159, 3.14159]
          region: {x_m: [0.45, 0.6], y_m: [-0.15, 0.15]}
        """)
    with Plant(load_scene(f), seed=1) as plant:
        assert plant.settle_report["still"], plant.settle_report
        lo, hi = _aabb(plant, "duck")
        fp = _footprint_points(plant, "duck")
        assert abs(lo[2] - plant.table_top_z) < 0.003  # placed and resting on the table
        e = _estimate(plant, "duck")
    assert e.shape == "points" and e.category == "object"
    assert abs(e.top_z_m - hi[2]) < 0.004
    # Conservative: the true footprint is inside the estimate's box (1.5 pixels of slack).
    assert _outside_m(e, fp) < 0.003
    rep = _pick(tmp_path, f, "duck", seed=1)
    assert _lifted(rep), rep["failure"]


def test_lying_cylinder_bound_and_pick(tmp_path):
    f = _scene(tmp_path, """\
        - name: can
          shape: cylinder
          radius_m: 0.025
          height_m: 0.12
          orientation: lying
          mass_kg: 0.1
          yaw_rad: [-3.14159, 3.14159]
          region: {x_m: [0.45, 0.6], y_m: [-0.15, 0.15]}
        """)
    for seed in (0, 1):
        with Plant(load_scene(f), seed=seed) as plant:
            lo, hi = _aabb(plant, "can")
            fp = _footprint_points(plant, "can")
            assert abs((hi[2] - lo[2]) - 0.05) < 0.002  # it lies on its side
            e = _estimate(plant, "can")
        assert e.shape == "points"  # the upright-cylinder model does not describe it
        assert abs(e.top_z_m - hi[2]) < 0.003
        assert _outside_m(e, fp) < 0.003
        assert e.size_m["x_m"] < 0.12 + 0.02 and e.size_m["y_m"] < 0.05 + 0.02  # not wildly conservative
        rep = _pick(tmp_path, f, "can", seed=seed)
        assert _lifted(rep), (seed, rep["failure"])


def test_tilted_urdf_rests_as_placed_and_is_picked(tmp_path):
    # A jenga block (150 x 50 x 30 mm) rolled a quarter turn stands on its 150 x 30 side.
    f = _scene(tmp_path, """\
        - name: block
          shape: urdf
          urdf: jenga/jenga.urdf
          roll_rad: 1.5708
          footprint_m: 0.08
          mass_kg: 0.05
          yaw_rad: [-3.14159, 3.14159]
          region: {x_m: [0.48, 0.58], y_m: [-0.1, 0.1]}
        """)
    with Plant(load_scene(f), seed=0) as plant:
        lo, hi = _aabb(plant, "block")
        fp = _footprint_points(plant, "block")
        assert plant.settle_report["still"], plant.settle_report
        assert abs((hi[2] - lo[2]) - 0.05) < 0.003 and abs(lo[2] - plant.table_top_z) < 0.003
        e = _estimate(plant, "block")
    assert e.shape == "points"
    assert abs(e.top_z_m - hi[2]) < 0.003
    assert _outside_m(e, fp) < 0.003
    rep = _pick(tmp_path, f, "block", seed=0)
    assert _lifted(rep), rep["failure"]


def test_model_that_does_not_explain_the_points_is_not_used(tmp_path):
    # A ball labelled 'box': the box model leaves most of the round surface unexplained.
    f = _scene(tmp_path, """\
        - name: thing
          category: box
          shape: sphere
          radius_m: 0.03
          mass_kg: 0.1
          region: {x_m: [0.45, 0.6], y_m: [-0.15, 0.15]}
        """)
    with Plant(load_scene(f), seed=0) as plant:
        e = _estimate(plant, "thing")
        pos, _ = plant.true_pose("thing")
    assert e.shape == "points"
    assert "box model does not explain the points" in e.features["model_rejected"]
    assert math.hypot(e.position_m[0] - pos[0], e.position_m[1] - pos[1]) < 0.006
    rep = _pick(tmp_path, f, "thing", seed=0)
    assert _lifted(rep), rep["failure"]


def test_user_category_is_estimated_from_points(tmp_path):
    f = _scene(tmp_path, """\
        - name: gadget
          category: widget
          shape: box
          size_m: [0.04, 0.07, 0.05]
          mass_kg: 0.1
          position_m: [0.52, 0.05]
        """)
    with Plant(load_scene(f), seed=0) as plant:
        e = _estimate(plant, "gadget")
        fp = _footprint_points(plant, "gadget")
    assert e.shape == "points" and e.category == "widget"
    assert _outside_m(e, fp) < 0.003


def test_near_stroke_box_is_lifted(tmp_path):
    # 77 mm across for the 80 mm stroke: less than the default 4 mm clearance on each side, more
    # than the estimate's uncertainty.
    f = _scene(tmp_path, """\
        - name: box
          shape: box
          size_m: [0.077, 0.12, 0.06]
          mass_kg: 0.2
          yaw_rad: [-3.14159, 3.14159]
          region: {x_m: [0.45, 0.6], y_m: [-0.1, 0.1]}
        """)
    rep = _pick(tmp_path, f, "box", seed=0)
    assert _lifted(rep), rep["failure"]
    assert rep["safety"]["peak_force_n"] < 40


def test_scene_rejects_a_reserved_category_and_a_missing_mesh(tmp_path):
    from bt_manip.errors import TaskError

    f = _scene(tmp_path, """\
        - name: thing
          category: table
          shape: mesh
          mesh: no_such_file.obj
          footprint_m: 0.05
          mass_kg: 0.1
          position_m: [0.5, 0.0]
        """)
    with pytest.raises(TaskError) as ei:
        load_scene(f)
    assert "not an object category" in str(ei.value)
    f2 = _scene(tmp_path, """\
        - name: thing
          shape: mesh
          mesh: no_such_file.obj
          footprint_m: 0.05
          mass_kg: 0.1
          position_m: [0.5, 0.0]
        """, "s2.yaml")
    with pytest.raises(TaskError) as ei:
        load_scene(f2)
    assert "s2.yaml:" in str(ei.value) and "mesh file not found: no_such_file.obj" in str(ei.value)


def test_urdf_glob_draws_a_file_per_seed_scaled_to_fit(tmp_path):
    f = _scene(tmp_path, """\
        - name: thing
          shape: urdf
          urdf: random_urdfs/00[1-9]/*.urdf
          fit_width_m: 0.05
          footprint_m: 0.09
          mass_kg: 0.1
          region: {x_m: [0.5, 0.55], y_m: [-0.05, 0.05]}
        """)
    scene = load_scene(f)
    sizes = set()
    for seed in range(4):
        with Plant(scene, seed=seed) as plant:
            b = plant.objects["thing"].body
            visual = p.getVisualShapeData(b, physicsClientId=plant.client)
            sizes.add((visual[0][4], tuple(round(s, 4) for s in visual[0][3])))  # mesh file, scale
            lo, hi = _aabb(plant, "thing")
            # Scaled as loaded: the narrower footprint side fits (it may have tipped when dropped).
            assert min(hi[0] - lo[0], hi[1] - lo[1]) < 0.05 + 0.03
    assert len(sizes) >= 2  # not the same file every time


def _obj_extent(path: str) -> np.ndarray:
    """Extents (x, y, z) of the vertices of a Wavefront .obj file."""
    v = np.array([[float(t) for t in line.split()[1:4]] for line in open(path) if line.startswith("v ")])
    return v.max(0) - v.min(0)


def test_mesh_glob_is_scaled_to_fit(tmp_path):
    f = _scene(tmp_path, """\
        - name: thing
          shape: mesh
          mesh: random_urdfs/00[1-9]/*.obj
          fit_width_m: 0.05
          footprint_m: 0.09
          mass_kg: 0.1
          region: {x_m: [0.5, 0.55], y_m: [-0.05, 0.05]}
        """)
    scene = load_scene(f)
    files = set()
    for seed in range(3):
        with Plant(scene, seed=seed) as plant:
            b = plant.objects["thing"].body
            vis = p.getVisualShapeData(b, physicsClientId=plant.client)[0]
            path, scale = vis[4].decode(), np.array(vis[3])
            files.add(path)
            # Scaled so that the narrower side of its footprint as created is at most 50 mm (a mesh's
            # hull spans its vertices: 1 mm of slack for the hull's margin).
            ext = _obj_extent(path) * scale
            assert min(ext[0], ext[1]) < 0.05 + 0.001, (path, ext)
            # Resting on the table.
            assert p.getClosestPoints(b, plant.table, 0.002, physicsClientId=plant.client)
    assert len(files) >= 2
