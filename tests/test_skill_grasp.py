"""plan_grasp: candidates, friction-cone quality and both planners; NO_GRASP and IK_UNREACHABLE."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bt_manip
from bt_manip.grasping.candidates import candidates
from bt_manip.grasping.planners import PlanParams, plan
from bt_manip.grasping.quality import antipodal_margin, grasp_quality
from bt_manip.runner import run_task
from bt_manip.types import ObjectEstimate

from .conftest import run_cli

TABLE = 0.625
BASE = np.zeros(2)


def cup(x=0.5, y=0.0, unc=0.001):
    return ObjectEstimate("cup", "cylinder", (x, y, TABLE + 0.05), 0.0, {"radius_m": 0.035, "height_m": 0.10},
                          unc, "camera", TABLE, "cup")


def box(sx, sy, sz, yaw=0.3):
    return ObjectEstimate("box", "box", (0.5, 0.1, TABLE + sz / 2), yaw, {"x_m": sx, "y_m": sy, "z_m": sz},
                          0.001, "camera", TABLE, "box", 0.01)


def mug():
    return ObjectEstimate("mug", "mug", (0.5, 0.0, TABLE + 0.05), 0.4, {"radius_m": 0.041, "height_m": 0.10},
                          0.001, "camera", TABLE, "mug", 0.02,
                          features={"handle_dir": (-math.sin(0.4), math.cos(0.4)), "handle_reach_m": 0.0806,
                                    "handle_width_m": 0.011})


def test_cylinder_candidates_top_and_side():
    cands = candidates(cup(), 0.03, BASE)
    kinds = {c.kind for c in cands}
    assert kinds == {"top", "side"}
    top = [c for c in cands if c.kind == "top"]
    assert all(abs(c.width_m - 0.07) < 1e-9 and abs(c.pos[2] - (TABLE + 0.07)) < 1e-9 for c in top)
    # Side grasps keep the palm (0.035 m behind the TCP) off the cup and the hand off the table.
    for c in (c for c in cands if c.kind == "side"):
        assert c.pos[2] - TABLE >= 0.042 - 1e-9 and c.width_m <= 0.07 + 1e-9


def test_quality_prefers_centred_contacts():
    p = np.array([0.5, 0.0, 0.7])
    y = np.array([0.0, 1.0, 0.0])
    centred = [(p + 0.035 * y, -y), (p - 0.035 * y, y)]
    # A chord 25 mm off the axis: the normals tilt asin(25/35) = 45.6 deg from the closing line.
    q = p + np.array([0.025, 0, 0])
    half = math.sqrt(0.035 ** 2 - 0.025 ** 2)
    n1 = np.array([0.5, 0, 0.7]) - (q + half * y)
    n2 = np.array([0.5, 0, 0.7]) - (q - half * y)
    off = [(q + half * y, n1 / np.linalg.norm(n1)), (q - half * y, n2 / np.linalg.norm(n2))]
    assert antipodal_margin(centred, 0.5) == pytest.approx(math.atan(0.5))
    assert antipodal_margin(off, 0.5) == pytest.approx(math.atan(0.5) - math.asin(0.025 / 0.035), abs=1e-6)
    com = np.array([0.5, 0.0, 0.675])
    good = grasp_quality(centred, 0.5, com, 0.05, 2.0)
    assert good.force_closure and good.epsilon > 0.02
    # Carrying 2 N with mu 0.5 needs 1.5 * 2 / (2 * 0.5) = 3 N per finger.
    assert good.grip_needed_n == pytest.approx(3.0, rel=1e-6)
    # Far from the centre of mass (a mug's handle), the same weight needs a much firmer grip.
    x = np.array([1.0, 0, 0])
    h = np.array([0.5, 0.074, 0.693])
    handle = grasp_quality([(h + 0.0055 * x, -x), (h - 0.0055 * x, x)], 0.5, com, 0.05, 2.0)
    assert handle.grip_needed_n > 10 * good.grip_needed_n


def test_force_closure_ranks_and_drops():
    grasps, stats = plan(cup(), PlanParams(), BASE)
    assert grasps and stats["candidates"] == len(grasps) + stats["too_wide"] + stats["into_support"] + \
        stats["collide"] + stats["not_closure"]
    best = grasps[0]
    assert best.kind == "top" and best.meta["antipodal_margin_rad"] > 0.4 and best.meta["grip_ratio"] > 3
    # Points of a neighbour where the fingers would go: those grasps are dropped.
    y = np.linspace(-0.01, 0.01, 5)
    wall = np.array([[0.5 + dx, yy, TABLE + z] for dx in (-0.05, 0.05) for yy in y for z in (0.03, 0.06, 0.09)])
    crowded, st = plan(cup(), PlanParams(), BASE, obstacles=wall)
    assert st["collide"] > 0 and len(crowded) < len(grasps)
    from bt_manip.plant.geometry import quat_to_matrix

    for g in crowded:  # top grasps left close across y, with the fingers away from the points
        if g.kind == "top":
            assert abs(quat_to_matrix(g.orn())[0, 1]) < 0.6


def test_mug_body_too_wide_handle_kept():
    for planner in ("force_closure", "heuristic"):
        grasps, stats = plan(mug(), PlanParams(planner=planner), BASE)
        assert [g.kind for g in grasps] and {g.kind for g in grasps} == {"handle"}, planner
        assert stats["too_wide"] >= 1  # the 82 mm body
        g = grasps[0]
        # Mug-local (0, 0.074, 0.068): 0.0806 - 0.0066 out along the handle, 0.068 above the base.
        d = np.array(g.position_m[:2]) - np.array([0.5, 0.0])
        assert np.linalg.norm(d) == pytest.approx(0.074, abs=1e-6) and g.position_m[2] == pytest.approx(TABLE + 0.068)


def test_heuristic_is_the_shortest_dimension():
    grasps, _ = plan(box(0.12, 0.05, 0.07), PlanParams(planner="heuristic"), BASE)
    assert [round(g.width_m, 3) for g in grasps] == [0.05]  # 0.12 is wider than the stroke
    grasps, _ = plan(box(0.07, 0.05, 0.07), PlanParams(planner="heuristic"), BASE)
    assert [round(g.width_m, 3) for g in grasps] == [0.05, 0.07]
    # Friction and mass: 2 mu F below the load refuses.
    none, st = plan(cup(), PlanParams(planner="heuristic", mass_kg=3.0, grip_force_n=10.0), BASE)
    assert none == [] and st["too_heavy"]


def test_flat_box_top_grasp_keeps_fingertips_off_the_table():
    grasps, _ = plan(box(0.10, 0.06, 0.025), PlanParams(), BASE)
    assert grasps
    for g in grasps:
        assert g.position_m[2] - 0.012 >= TABLE + 0.004  # fingertips 12 mm beyond the TCP


def test_too_wide_box_is_no_grasp(write_task):
    scene = write_task("""\
        scene: wide
        objects:
          - {name: box, category: box, shape: box, size_m: [0.10, 0.095, 0.06], mass_kg: 0.3, position_m: [0.5, 0.0]}
        """, "wide.yaml")
    p = write_task(f"""\
        task: t
        scene: {scene}
        tree:
          sequence:
            - detect_object: {{target: box, output: "{{b}}"}}
            - plan_grasp: {{object: "{{b}}", output: "{{g}}"}}
        """)
    r = run_task(bt_manip.load_task(p))
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "NO_GRASP"
    assert "too wide" in r["failure"]["message"]


def test_out_of_reach_is_ik_unreachable_exit_1(write_task):
    # In view and seen well, but only reachable with the elbow through the table.
    scene = write_task("""\
        scene: far
        objects:
          - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2, position_m: [0.78, 0.30]}
        """, "far.yaml")
    p = write_task(f"""\
        task: t
        scene: {scene}
        tree:
          sequence:
            - detect_object: {{target: cup, output: "{{c}}"}}
            - plan_grasp: {{object: "{{c}}", output: "{{g}}"}}
            - approach: {{grasp: "{{g}}"}}
        """)
    r = run_cli("run", str(p), "--no-log", "--report", str(p.with_suffix(".json")))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert "IK_UNREACHABLE: none of" in r.stdout and "into the table" in r.stdout
