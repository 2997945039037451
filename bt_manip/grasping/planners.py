"""Grasp planners: rank antipodal candidates by force closure and reachability, or by a simple rule.

Both planners drop grasps that do not fit the 80 mm stroke (with the opening clearance) and grasps
whose hand would reach into the support surface.

* ``force_closure``: every candidate of :mod:`candidates` (top and side grasps, several yaws,
  positions and depths); drops grasps whose hand or approach path would hit other objects'
  points in the camera frame, and grasps that are not force closure or whose contacts leave the
  friction cones once perception's uncertainty tilts them; ranks the rest by a score of the
  antipodal margin, the wrench-space epsilon, and how far the commanded grip exceeds the grip
  needed to carry the weight; then checks IK (on the kinematic copy of the arm) in that order and
  puts the reachable grasps first.
* ``heuristic`` (the baseline): one top grasp across each graspable horizontal dimension (a box's
  sides, a cylinder's diameter, a mug's handle) at the object's centre, the shortest first; it
  refuses when friction cannot carry the weight at the commanded grip (2 mu F < load m g). It knows
  nothing of other objects, uncertainty, the centre of mass, or reach.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..plant.geometry import quat_angle, quat_to_matrix, yaw_of
from ..types import Grasp, ObjectEstimate
from . import gripper
from .candidate_type import Candidate
from .candidates import candidates
from .quality import grasp_quality

STROKE_M = 0.08
G = 9.81


@dataclass
class PlanParams:
    planner: str = "force_closure"
    friction: float = 0.5
    grip_force_n: float = 20.0
    mass_kg: float | None = None
    density_kg_m3: float = 1000.0
    depth_m: float = 0.03
    clearance_m: float = 0.004
    table_margin_m: float = 0.004
    standoff_m: float = 0.10
    load_factor: float = 1.5
    #: Current TCP orientation: grasps that need less turning of the hand rank higher.
    current_orn: tuple | None = None
    max_ik_checks: int = 24
    want_reachable: int = 4


def estimated_mass(est: ObjectEstimate, p: PlanParams) -> float:
    if p.mass_kg is not None:
        return p.mass_kg
    s = est.size_m
    if est.shape in ("cylinder", "mug"):
        vol = math.pi * s["radius_m"] ** 2 * s["height_m"]
    elif est.shape == "sphere":
        vol = 4.0 / 3.0 * math.pi * s["radius_m"] ** 3
    else:
        vol = s["x_m"] * s["y_m"] * s["z_m"]
    return p.density_kg_m3 * vol


def footprint_radius(est: ObjectEstimate) -> float:
    """Radius of the circle around the object's footprint (m)."""
    s = est.size_m
    if est.shape == "mug":
        return float(max(s["radius_m"], est.features.get("handle_reach_m", s["radius_m"])))
    if est.shape in ("cylinder", "sphere"):
        return float(s["radius_m"])
    return float(0.5 * math.hypot(s["x_m"], s["y_m"]))


def _opening(c: Candidate, p: PlanParams) -> float:
    return min(STROKE_M, c.width_m + 2 * p.clearance_m)


#: Least free gap (m) on each side of the object, beyond its position uncertainty, when the
#: opening is less than the width plus both clearances (an object near the stroke).
MIN_GAP_M = 0.0005


def fits(c: Candidate, p: PlanParams, uncertainty_m: float = 0.0) -> bool:
    """The object fits between the open fingers: with ``clearance_m`` on each side, or, near the
    stroke, with at least the position uncertainty and MIN_GAP_M on each side (the fingers are
    then checked against the object's points where the estimate has them)."""
    if c.width_m <= 0.003:
        return False
    if c.width_m + 2 * p.clearance_m <= STROKE_M + 1e-9:
        return True
    return c.width_m + 2 * min(p.clearance_m, uncertainty_m + MIN_GAP_M) <= STROKE_M + 1e-9


def clears_support(c: Candidate, est: ObjectEstimate, p: PlanParams) -> bool:
    open_w = _opening(c, p)
    low = min(gripper.lowest_point_z(c.pos, c.orn, open_w),
              gripper.lowest_point_z(c.pos - p.standoff_m * c.approach, c.orn, open_w))
    return low >= est.support_z_m + p.table_margin_m


def admissible(c: Candidate, est: ObjectEstimate, p: PlanParams, stats: dict) -> bool:
    """Fits the stroke and keeps the fingertips out of the support; counts a refusal in ``stats``."""
    if not fits(c, p, est.uncertainty_m):
        stats["too_wide"] += 1
        return False
    if not clears_support(c, est, p):
        stats["into_support"] += 1
        return False
    return True


def collides(c: Candidate, p: PlanParams, obstacles: np.ndarray) -> int:
    """Obstacle points inside the hand at the grasp or along the straight line in."""
    if len(obstacles) == 0:
        return 0
    open_w = _opening(c, p)
    n = 0
    for u in (0.0, 0.33, 0.66, 1.0):
        n += gripper.points_inside(obstacles, c.pos - u * p.standoff_m * c.approach, c.orn, open_w, 0.004)
    return n


#: Margin (m) by which the hand must clear the target's own bound (see :func:`hits_own_bound`).
OWN_MARGIN_M = 0.001


def hits_own_bound(c: Candidate, p: PlanParams, bound: np.ndarray) -> int:
    """Points of the target's conservative bound inside the open hand at the grasp or on the
    straight line in (only estimates sampled on a cloud carry a bound)."""
    if len(bound) == 0:
        return 0
    open_w = _opening(c, p)
    n = 0
    for u in (0.0, 0.33, 0.66, 1.0):
        n += gripper.points_inside(bound, c.pos - u * p.standoff_m * c.approach, c.orn, open_w, OWN_MARGIN_M)
    return n


def quality_key(c: Candidate, com: np.ndarray) -> tuple:
    """Key under which candidates share one :func:`grasp_quality`.

    The quality depends only on the two contacts relative to the centre of mass, and not on their
    order; a turn about the vertical axis through the centre of mass turns every contact wrench by
    an orthogonal map of wrench space (forces and torques turn alike), which leaves the
    wrench-space epsilon, the lift wrench's direction and the antipodal angles as they are. So the
    key is the contacts in a frame turned to put the first contact's offset on +x, the order with
    the smaller key first, rounded to 1e-9 (rounding only ever separates equal configurations,
    which are then computed twice). A cylinder's 72 candidates need 7 hulls instead of 72.
    A near-vertical normal gets its own key: its friction cone's edges are not laid out relative
    to the horizontal (see ``contact_wrenches``), so a turned copy is not the same cone.
    """
    if any(abs(float(n[2])) > 0.999 for _, n in c.contacts):
        return ("exact", tuple(v.tobytes() for pt in c.contacts for v in pt), c.normal_uncertainty_rad)

    def canonical(pair) -> tuple:
        (p0, n0), (p1, n1) = pair
        r0, r1 = p0 - com, p1 - com
        phi = math.atan2(float(r0[1]), float(r0[0]))
        cs, sn = math.cos(phi), math.sin(phi)
        out = []
        for v in (r0, n0, r1, n1):
            x, y, z = float(v[0]), float(v[1]), float(v[2])
            out += [round(cs * x + sn * y, 9) + 0.0, round(-sn * x + cs * y, 9) + 0.0, round(z, 9) + 0.0]
        return tuple(out)

    return ("turned", min(canonical(c.contacts), canonical(c.contacts[::-1])), c.normal_uncertainty_rad)


def to_grasp(c: Candidate, est: ObjectEstimate, score: float, meta: dict) -> Grasp:
    R = quat_to_matrix(c.orn)
    bottom = np.array([est.position_m[0], est.position_m[1], est.support_z_m])
    offset = R.T @ (bottom - c.pos)
    meta = dict(meta)
    meta.update({"label": c.label, "object_in_tcp_m": tuple(float(v) for v in offset),
                 "object_yaw_rel_rad": float(est.yaw_rad - yaw_of(c.orn)),
                 "object_height_m": float(est.height_m), "support_z_m": float(est.support_z_m),
                 "object_radius_m": footprint_radius(est), "object_shape": est.shape})
    return Grasp(tuple(float(v) for v in c.pos), tuple(float(v) for v in c.orn), float(c.width_m),
                 tuple(float(v) for v in c.approach), float(score), c.kind, est.name, None, meta)


def plan_force_closure(est: ObjectEstimate, p: PlanParams, base_xy, obstacles: np.ndarray,
                       reach: Callable | None) -> tuple[list[Grasp], dict]:
    cands = candidates(est, p.depth_m, base_xy)
    stats = {"candidates": len(cands), "too_wide": 0, "into_support": 0, "collide": 0, "not_closure": 0}
    own = np.asarray(est.features.get("bound", np.zeros((0, 3))), dtype=float)
    if len(own):
        stats["hits_object"] = 0
    m = estimated_mass(est, p)
    com = np.array(est.position_m)
    rho = max(est.size_m.get("radius_m", 0.0), 0.5 * max(est.size_m.get("x_m", 0), est.size_m.get("y_m", 0)),
              0.5 * est.height_m, 0.02)
    scored = []
    qualities: dict = {}
    for c in cands:
        if not admissible(c, est, p, stats):
            continue
        if collides(c, p, obstacles):
            stats["collide"] += 1
            continue
        if len(own) and hits_own_bound(c, p, own):
            stats["hits_object"] += 1
            continue
        # The quality (a convex hull in wrench space: the planner's main cost) is computed once per
        # contact configuration; candidates that differ only in the hand's flip or by a turn about
        # the vertical axis through the centre of mass share it (see quality_key).
        key = quality_key(c, com)
        q = qualities.get(key)
        if q is None:
            q = qualities[key] = grasp_quality(c.contacts, p.friction, com, rho, m * G, c.normal_uncertainty_rad,
                                               load_factor=p.load_factor)
        if not q.force_closure or q.antipodal_margin_rad <= 0:
            stats["not_closure"] += 1
            continue
        cone = math.atan(p.friction)
        ratio = p.grip_force_n / q.grip_needed_n if q.grip_needed_n > 0 else math.inf
        score = (0.4 * min(1.0, q.antipodal_margin_rad / cone) + 0.3 * min(1.0, q.epsilon / 0.05)
                 + 0.3 * min(1.0, max(0.0, (ratio - 1.0) / 2.0)))
        if ratio < 1.0:
            score *= 0.3  # the grip we command cannot carry the load: keep only as a last resort
        score += 0.05 * (STROKE_M - c.width_m) / STROKE_M
        if p.current_orn is not None:
            score -= 0.15 * quat_angle(c.orn, p.current_orn) / math.pi
        scored.append((score, c, q, ratio))
    scored.sort(key=lambda t: -t[0])
    out: list[Grasp] = []
    checks = reachable = 0
    for score, c, q, ratio in scored:
        meta = {"planner": "force_closure", **q.as_dict(), "grip_ratio": round(min(ratio, 99.0), 3),
                "mass_estimate_kg": round(m, 3)}
        g = to_grasp(c, est, score, meta)
        if reach is not None and checks < p.max_ik_checks and reachable < p.want_reachable:
            checks += 1
            ok_pre, _ = reach(g.pregrasp(p.standoff_m), g.orn())
            ok = ok_pre and reach(g.pos(), g.orn())[0]
            g = Grasp(g.position_m, g.orientation_xyzw, g.width_m, g.approach_dir, g.quality, g.kind, g.object,
                      bool(ok), g.meta)
            reachable += int(ok)
        out.append(g)
    order = {True: 0, None: 1, False: 2}
    out.sort(key=lambda g: (order[g.reachable], -g.quality))
    stats.update({"ranked": len(out), "ik_checks": checks, "reachable": reachable})
    return out, stats


def plan_heuristic(est: ObjectEstimate, p: PlanParams, base_xy, obstacles=None, reach=None) -> tuple[list[Grasp], dict]:
    c0 = np.array(est.position_m)
    radial = math.atan2(c0[1] - base_xy[1], c0[0] - base_xy[0])
    cands = [c for c in candidates(est, p.depth_m, base_xy) if c.kind in ("top", "handle")]
    stats = {"candidates": len(cands), "too_wide": 0, "into_support": 0}
    m = estimated_mass(est, p)
    if 2 * p.friction * p.grip_force_n < p.load_factor * m * G:
        stats["too_heavy"] = True
        return [], stats
    best: dict[tuple, tuple] = {}
    for c in cands:
        if np.linalg.norm(c.pos[:2] - c0[:2]) > 1e-6 and c.kind != "handle":
            continue  # the object's centre only
        if not admissible(c, est, p, stats):
            continue
        # One grasp per dimension: the closing direction most across the radial line.
        key = (c.kind, round(c.width_m, 4))
        align = abs(math.cos(math.atan2(c.closing[1], c.closing[0]) - (radial + math.pi / 2)))
        if key not in best or align > best[key][0] + 1e-9:
            best[key] = (align, c)
    chosen = sorted((c for _, c in best.values()), key=lambda c: c.width_m)
    out = [to_grasp(c, est, 1.0 - c.width_m / STROKE_M, {"planner": "heuristic", "mass_estimate_kg": round(m, 3)})
           for c in chosen]
    stats["ranked"] = len(out)
    return out, stats


PLANNERS = {"force_closure": plan_force_closure, "heuristic": plan_heuristic}


def plan(est: ObjectEstimate, p: PlanParams, base_xy, obstacles: np.ndarray | None = None,
         reach: Callable | None = None) -> tuple[list[Grasp], dict]:
    obstacles = np.zeros((0, 3)) if obstacles is None else obstacles
    return PLANNERS[p.planner](est, p, base_xy, obstacles, reach)
