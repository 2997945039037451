"""``plan_place``: where to put a held object: in a container (a tray), on top of another object, or on a
free spot of the table; from the camera."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from py_trees.common import Status
from pydantic import Field, model_validator

from ..errors import did_you_mean
from ..plant.geometry import quat_to_matrix, wrap_half_turn
from ..plant.scene import CATEGORY_MODELS
from ..spec.base import BBReadOf, BBWriteOf, Spec, WorldM, is_bb_ref
from ..types import ObjectEstimate, PlaceTarget
from .base import Skill
from .detect_object import NamedTargetSpec, NameOrKey, name_of

#: Half size of a finger's footprint (m) and how far its centre sits beyond the opening's edge.
FINGER_HALF_M = 0.015
FINGER_OFFSET_M = 0.011


class TableRegion(Spec):
    """A rectangle of the table top, in world metres."""

    x_m: tuple[WorldM, WorldM] = Field(..., description="[low, high] x range (m, world).")
    y_m: tuple[WorldM, WorldM] = Field(..., description="[low, high] y range (m, world).")

    @model_validator(mode="after")
    def _ordered(self) -> "TableRegion":
        for name, (lo, hi) in (("x_m", self.x_m), ("y_m", self.y_m)):
            if not lo < hi:
                raise ValueError(f"{name}: low {lo} must be below high {hi}")
        return self


class PlanPlaceSpec(NamedTargetSpec):
    """Choose where to put the object in ``object``: inside ``container``, on top of ``support``, or
    on a free spot of the table in ``table_region``; write a PlaceTarget to ``output``."""

    container: str | None = Field(None, description="Name of the container object in the scene (a tray).")
    support: NameOrKey | None = Field(None, description="Object to put it on top of: its name, or a blackboard "
                                      "key \"{key}\" holding its ObjectEstimate (or a name); it is seen again "
                                      "in a fresh frame, its top is the surface.")
    table_region: TableRegion | None = Field(None, description="A rectangle of the table, {x_m: [lo, hi], "
                                             "y_m: [lo, hi]}: the free spot nearest its centre.")
    object: BBReadOf("ObjectEstimate") = Field(..., description="Blackboard key of the ObjectEstimate of the object to put there.")
    grasp: BBReadOf("Grasp") = Field(..., description="Blackboard key of the grasp it is held with (where the fingers are).")
    output: BBWriteOf("PlaceTarget") = Field(..., description="Blackboard key that receives the PlaceTarget.")
    clearance_m: float = Field(0.012, ge=0.0, le=0.1, description="Free gap kept to walls and to other objects (m).")
    grid_m: float = Field(0.01, gt=0.002, le=0.05, description="Spacing of the candidate spots (m).")
    align_yaw: bool = Field(True, description="On a support: turn a box on a box so that their long sides are "
                            "along each other (modulo a half turn); otherwise the hand's yaw is kept.")

    @model_validator(mode="after")
    def _one_place(self) -> "PlanPlaceSpec":
        given = [n for n in ("container", "support", "table_region") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'container' (into a tray), 'support' (on top of an object) "
                             f"or 'table_region' (a free spot on the table); got {', '.join(given) or 'none'}")
        return self

    def cross_check(self, task):
        field = next(n for n in ("container", "support", "table_region") if getattr(self, n) is not None)
        if task.scene_objects is None:
            return [(field, "plan_place needs a scene: the task has no 'scene'")]
        name = self.container if self.container is not None else self.support
        if name is None or is_bb_ref(name):
            return []
        if name not in task.scene_objects:
            return [(field, f"no object '{name}' in the scene"
                            f"{did_you_mean(name, task.scene_objects)}; objects: "
                            f"{', '.join(sorted(task.scene_objects)) or 'none'}")]
        cat = _category(task, name)
        if cat is None:
            return []
        is_cont = CATEGORY_MODELS.get(cat) == "container"
        if self.container is not None and not is_cont:
            return [("container", f"'{name}' is a {cat}, not a container (a tray): to put the object on top of "
                                  f"it, write support: {name}")]
        if self.support is not None and is_cont:
            return [("support", f"'{name}' is a container ({cat}): to put the object into it, write "
                                f"container: {name}")]
        return []


def _category(task, name: str) -> str | None:
    scene = getattr(task, "scene", None)
    for o in getattr(getattr(scene, "spec", None), "objects", ()) or ():
        if o.name == name:
            return getattr(o, "kind", None) or getattr(o, "category", None)
    return None


def long_side_yaw(est: ObjectEstimate) -> float:
    """Yaw (rad) of a box estimate's longer horizontal side, whichever of its axes the fit called x."""
    turn = 0.0 if est.size_m["x_m"] >= est.size_m["y_m"] else math.pi / 2
    return float(wrap_half_turn(est.yaw_rad + turn))


def body_radius(est: ObjectEstimate) -> float:
    """Radius of a circle around the object's footprint (m)."""
    sz = est.size_m
    if est.shape == "mug":
        return float(max(sz["radius_m"], est.features.get("handle_reach_m", sz["radius_m"])))
    if est.shape == "cylinder":
        return float(sz["radius_m"])
    return float(0.5 * math.hypot(sz["x_m"], sz["y_m"]))


class PlanPlace(Skill):
    """Render a frame, fit the container, and pick a free spot and hand yaw for the object.

    The container's flat floor comes from its points; everything else seen above the container
    (objects already in it) is an obstacle. A spot is free when the object's footprint circle keeps
    ``clearance_m`` to the floor's edge and to every obstacle point, and the two open fingers (at the
    grasp's opening, turned to one of twelve yaws about the vertical) keep it too; of the free
    spots, the one nearest the container's corner farthest from the robot is chosen, so that the
    container fills from one side.

    With ``support``: the support is fitted again in a fresh frame (the estimate on its key, when
    it holds one, if the support is hidden now, e.g. under the held object); the spot is its
    centre, the surface its top, and with ``align_yaw`` a box goes on a box with its long side along
    the support's long side (whichever axis each fit calls x). With
    ``table_region``: every point the camera sees of other objects is an obstacle; the free spot
    (the object's footprint circle and the open fingers, ``clearance_m`` to every point) nearest
    the rectangle's centre is chosen, the hand's yaw kept.

    SUCCESS when a spot is found (a PlaceTarget is written to ``output``); FAILURE with
    ``NO_CONTAINER`` when the container is not in view (or what is in view under that name is not a
    container: the message says what it is), ``NO_SUPPORT`` when the support is neither in view nor
    on its key, ``NO_PLACE`` when no spot is free, ``TYPE_MISMATCH`` when a ``support`` key holds
    neither a name nor an estimate. Never RUNNING.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("NO_CONTAINER", "NO_SUPPORT", "NO_PLACE", "TYPE_MISMATCH")

    def poll(self) -> Status:
        if self.spec.support is not None:
            return self.on_support()
        if self.spec.table_region is not None:
            return self.on_table()
        return self.in_container()

    def in_container(self) -> Status:
        from ..perception.detector import MIN_PIXELS, estimate_instance
        from ..perception.points import backproject

        est: ObjectEstimate = self.read("object")
        grasp = self.read("grasp")
        frame = self.plant.capture()
        inst = frame.instance_of(self.spec.container)
        cont = estimate_instance(frame, inst) if inst is not None else None
        if cont is None:
            n_px = int((frame.segmentation == inst).sum()) if inst is not None else 0
            why = f"too few pixels to fit ({n_px} px; {MIN_PIXELS} needed)" if n_px else "not in view"
            return self.fail("NO_CONTAINER", f"container '{self.spec.container}' is {why}")
        if cont.shape != "container":
            return self.fail("NO_CONTAINER", f"'{self.spec.container}' is in view, but it is a {cont.category} "
                             f"({cont.shape}), not a container: to put '{est.name}' on top of it, use "
                             f"support: {self.spec.container}")
        c = np.array(cont.position_m[:2])
        yaw = cont.yaw_rad
        R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        ix, iy = cont.features["inner_half_m"]
        floor = float(cont.features["floor_z_m"])
        ox, oy = cont.size_m["x_m"] / 2, cont.size_m["y_m"] / 2
        # Obstacles: points of other things over the container (not the object to place).
        ids = [i for i, (n, cat) in frame.labels.items()
               if n not in (self.spec.container, est.name) and cat not in ("table", "robot")]
        pts = backproject(frame, np.isin(frame.segmentation, ids)) if ids else np.zeros((0, 3))
        if len(pts):
            loc = (pts[:, :2] - c) @ R
            pts = pts[(np.abs(loc[:, 0]) <= ox) & (np.abs(loc[:, 1]) <= oy) & (pts[:, 2] > floor + 0.005)]
        obst = pts[:, :2]
        clr = self.spec.clearance_m
        # Spots: the floor, less a clearance; each spot is checked with the object's own footprint.
        g = self.spec.grid_m
        xs = np.arange(-ix + clr, ix - clr + 1e-9, g)
        ys = np.arange(-iy + clr, iy - clr + 1e-9, g)
        grid = np.array([(x, y) for x in xs for y in ys]) if len(xs) and len(ys) else np.zeros((0, 2))
        world = c + grid @ R.T
        y_axis = quat_to_matrix(grasp.orn())[:, 1]
        now = math.atan2(y_axis[1], y_axis[0])
        yaws = sorted((k * math.pi / 12 for k in range(12)), key=lambda a: abs(wrap_half_turn(a - now)))
        # The palm, 0.035-0.135 m above the TCP, spans +-0.106 m along the closing axis and
        # +-0.036 m across: obstacles taller than its lowest point must stay out of that footprint.
        tcp_z = floor - float(grasp.meta.get("object_in_tcp_m", (0.0, 0.0, 0.0))[2])
        tall = obst[pts[:, 2] > tcp_z + 0.035 - clr] if len(pts) else np.zeros((0, 2))
        half_open = min(0.08, grasp.width_m + 0.01) / 2 + FINGER_OFFSET_M
        feasible = np.zeros((len(yaws), len(world)), dtype=bool)
        for n, a in enumerate(yaws):
            boxes = self.footprint(est, grasp, a, half_open)  # (centre offset, axis u, half u, half v)
            ok = np.ones(len(world), dtype=bool)
            for off, u, hu, hv, obstacles in [(b[0], b[1], b[2], b[3], obst) for b in boxes] + [
                    (np.zeros(2), np.array([math.cos(a), math.sin(a)]), 0.106, 0.036, tall)]:
                v = np.array([-u[1], u[0]])
                centres = world + off
                # Inside the container: the box's corners within the rim, less the clearance.
                for su in (1, -1):
                    for sv in (1, -1):
                        q = (centres + su * hu * u + sv * hv * v - c) @ R
                        if obstacles is not tall:
                            ok &= (np.abs(q[:, 0]) <= ix - clr) & (np.abs(q[:, 1]) <= iy - clr) if hu < 0.1 else \
                                (np.abs(q[:, 0]) <= ox) & (np.abs(q[:, 1]) <= oy)
                if len(obstacles):
                    rel = obstacles[None, :, :] - centres[:, None, :]
                    hit = (np.abs(rel @ u) <= hu + clr) & (np.abs(rel @ v) <= hv + clr)
                    ok &= ~hit.any(axis=1)
            feasible[n] = ok
        free = feasible.any(axis=0)
        if not free.any():
            return self.fail("NO_PLACE", f"no free spot for '{est.name}' ({self.size_text(est)}, fingers "
                             f"{2 * half_open:.3f} m apart) in '{self.spec.container}' (floor {2 * ix:.3f} x "
                             f"{2 * iy:.3f} m, {len(obst)} points of other objects in it)")
        # Fill from the far side: the spots deepest along the container axis that points away from
        # the robot, and along that wall from its far end.
        base = np.array(self.plant.spec.robot.base_position_m[:2])
        away = (c - base) @ R  # container axes, as seen from the robot
        ax = 0 if abs(away[0]) >= abs(away[1]) else 1
        depth = grid[:, ax] * math.copysign(1.0, away[ax])
        side = grid[:, 1 - ax] * math.copysign(1.0, away[1 - ax] if abs(away[1 - ax]) > 1e-6 else 1.0)
        key = np.where(free, -np.round(depth / g) * 1e3 - side, np.inf)
        k = int(np.argmin(key))
        best = world[k]
        a = yaws[int(np.argmax(feasible[:, k]))]
        dmin = float(np.min(np.linalg.norm(obst - best, axis=1))) if len(obst) else math.inf
        top = float(np.max(pts[:, 2])) if len(pts) else floor
        target = PlaceTarget((float(best[0]), float(best[1]), floor), yaw_rad=None, container=self.spec.container,
                             closing_yaw_rad=float(a), clearance_m=float(min(dmin, 1.0)),
                             meta={"free_spots": int(free.sum()), "obstacle_top_z_m": top})
        self.write("output", target)
        near = "no other objects" if not len(obst) else f"{dmin:.3f} m from its centre to the nearest object"
        self.feedback_message = (f"spot in {self.spec.container} [x {best[0]:.3f} m, y {best[1]:.3f} m, floor "
                                 f"{floor:.3f} m, fingers at {math.degrees(a):.0f} deg; "
                                 f"{int(free.sum())} free of {len(world)}; {near}]")
        return Status.SUCCESS

    def on_support(self) -> Status:
        from ..perception.detector import estimate_instance

        est: ObjectEstimate = self.read("object")
        s = self.spec
        given = s.support
        stored = None
        if is_bb_ref(given):
            value = self.read("support")
            name = name_of(value)
            if name is None:
                return self.fail("TYPE_MISMATCH", f"support {given} holds {value!r} ({type(value).__name__}), "
                                 "not an object name or an ObjectEstimate")
            stored = value if isinstance(value, ObjectEstimate) else None
        else:
            name = given
        if name == est.name:
            return self.fail("NO_SUPPORT", f"'{name}' is the object being placed; it cannot be its own support")
        frame = self.plant.capture()
        inst = frame.instance_of(name)
        seen = estimate_instance(frame, inst) if inst is not None else None
        sup, source = seen, "seen now"
        if sup is None or sup.uncertainty_m > 0.01:
            if stored is None:
                why = "not in view" if seen is None else f"too uncertain ({seen.uncertainty_m * 1000:.3g} mm)"
                return self.fail("NO_SUPPORT", f"support '{name}' is {why} in the frame at t={frame.sim_time_s:.2f} s")
            sup, source = stored, f"from {given}, t={stored.sim_time_s:.2f} s"
        if sup.shape == "container":
            return self.fail("NO_SUPPORT", f"'{name}' is a container: use container: {name} to put "
                             f"'{est.name}' into it")
        top = float(sup.top_z_m)
        yaw = None
        if s.align_yaw and sup.shape == "box" and est.shape == "box":
            yaw = wrap_half_turn(long_side_yaw(sup) - (long_side_yaw(est) - est.yaw_rad))
        target = PlaceTarget((float(sup.position_m[0]), float(sup.position_m[1]), top), yaw_rad=yaw,
                             container=None, closing_yaw_rad=None, clearance_m=0.0,
                             meta={"support": name, "obstacle_top_z_m": top, "support_source": source})
        self.write("output", target)
        turn = "" if yaw is None else f", yaw {math.degrees(yaw):.0f} deg (long sides along the support's)"
        self.feedback_message = (f"on top of {name} [x {sup.position_m[0]:.3f} m, y {sup.position_m[1]:.3f} m, "
                                 f"surface {top:.3f} m{turn}; {source}]")
        return Status.SUCCESS

    def on_table(self) -> Status:
        from ..perception.points import backproject

        est: ObjectEstimate = self.read("object")
        grasp = self.read("grasp")
        s = self.spec
        frame = self.plant.capture()
        ids = [i for i, (n, cat) in frame.labels.items() if n != est.name and cat not in ("table", "robot")]
        pts = backproject(frame, np.isin(frame.segmentation, ids)) if ids else np.zeros((0, 3))
        table_z = float(self.plant.table_top_z)
        pts = pts[pts[:, 2] > table_z + 0.005] if len(pts) else pts
        obst = pts[:, :2]
        half_open = min(0.08, grasp.width_m + 0.01) / 2 + FINGER_OFFSET_M
        radius = max(body_radius(est), half_open + FINGER_HALF_M) + s.clearance_m
        (x0, x1), (y0, y1) = s.table_region.x_m, s.table_region.y_m
        xs = np.arange(x0, x1 + 1e-9, s.grid_m)
        ys = np.arange(y0, y1 + 1e-9, s.grid_m)
        grid = np.array([(x, y) for x in xs for y in ys])
        if len(obst):
            d = np.min(np.linalg.norm(grid[:, None, :] - obst[None, :, :], axis=2), axis=1)
        else:
            d = np.full(len(grid), np.inf)
        free = d >= radius
        if not free.any():
            return self.fail("NO_PLACE", f"no free spot for '{est.name}' (footprint and fingers within "
                             f"{radius:.3f} m of its centre) in x {x0:.2f}..{x1:.2f} m, y {y0:.2f}..{y1:.2f} m "
                             f"({len(obst)} points of other objects seen)")
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        dist = np.where(free, np.linalg.norm(grid - centre, axis=1), np.inf)
        k = int(np.argmin(dist))
        best = grid[k]
        target = PlaceTarget((float(best[0]), float(best[1]), table_z), yaw_rad=None, container=None,
                             closing_yaw_rad=None, clearance_m=float(min(d[k], 1.0)),
                             meta={"free_spots": int(free.sum()),
                                   "obstacle_top_z_m": float(np.max(pts[:, 2])) if len(pts) else table_z})
        self.write("output", target)
        near = "no other objects" if not len(obst) else f"{d[k]:.3f} m from its centre to the nearest object"
        self.feedback_message = (f"spot on the table [x {best[0]:.3f} m, y {best[1]:.3f} m, surface {table_z:.3f} m; "
                                 f"{int(free.sum())} free of {len(grid)}; {near}]")
        return Status.SUCCESS

    @staticmethod
    def size_text(est: ObjectEstimate) -> str:
        return ", ".join(f"{k[:-2]} {v:.3f} m" for k, v in est.size_m.items())

    @staticmethod
    def footprint(est: ObjectEstimate, grasp, closing_yaw: float, half_open: float) -> list:
        """Rectangles (centre offset, unit axis u, half length along u, half width) the object and
        the two fingers cover on the floor when the closing axis points at ``closing_yaw``."""
        u = np.array([math.cos(closing_yaw), math.sin(closing_yaw)])
        out = []
        if est.shape == "box":
            y_axis = quat_to_matrix(grasp.orn())[:, 1]
            rel = est.yaw_rad - math.atan2(y_axis[1], y_axis[0])  # box x axis relative to the closing axis
            a = closing_yaw + rel
            bx = np.array([math.cos(a), math.sin(a)])
            out.append((np.zeros(2), bx, est.size_m["x_m"] / 2, est.size_m["y_m"] / 2))
        else:
            r = body_radius(est)
            out.append((np.zeros(2), u, r, r))
        for sgn in (1.0, -1.0):
            out.append((sgn * half_open * u, u, FINGER_HALF_M, FINGER_HALF_M))
        return out
