"""``plan_place``: find a free spot for an object inside a container (a tray), with the camera."""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status
from pydantic import Field

from ..errors import did_you_mean
from ..plant.geometry import quat_to_matrix, wrap_half_turn
from ..spec.base import BBReadOf, BBWriteOf, NodeSpec
from .base import Skill
from .types import ObjectEstimate, PlaceTarget

#: Half size of a finger's footprint (m) and how far its centre sits beyond the opening's edge.
FINGER_HALF_M = 0.015
FINGER_OFFSET_M = 0.011


class PlanPlaceSpec(NodeSpec):
    """Choose where in ``container`` to put the object in ``object``; write a PlaceTarget to ``output``."""

    container: str = Field(..., description="Name of the container object in the scene (a tray).")
    object: BBReadOf("ObjectEstimate") = Field(..., description="Blackboard key of the ObjectEstimate of the object to put there.")
    grasp: BBReadOf("Grasp") = Field(..., description="Blackboard key of the grasp it is held with (where the fingers are).")
    output: BBWriteOf("PlaceTarget") = Field(..., description="Blackboard key that receives the PlaceTarget.")
    clearance_m: float = Field(0.012, ge=0.0, le=0.1, description="Free gap kept to walls and to other objects (m).")
    grid_m: float = Field(0.01, gt=0.002, le=0.05, description="Spacing of the candidate spots (m).")

    def cross_check(self, task):
        if task.scene_objects is None:
            return [("container", "plan_place needs a scene: the task has no 'scene'")]
        if self.container not in task.scene_objects:
            return [("container", f"no object '{self.container}' in the scene"
                                  f"{did_you_mean(self.container, task.scene_objects)}; objects: "
                                  f"{', '.join(sorted(task.scene_objects)) or 'none'}")]
        return []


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

    SUCCESS when a spot is found (a PlaceTarget, with the closing-axis yaw to turn the hand to, is
    written to ``output``); FAILURE with ``NO_CONTAINER`` when the container is not in view,
    ``NO_PLACE`` when no spot is free. Never RUNNING.
    """

    def poll(self) -> Status:
        from ..perception.detector import estimate_instance
        from ..perception.points import backproject

        est: ObjectEstimate = self.read("object")
        grasp = self.read("grasp")
        frame = self.plant.capture()
        inst = frame.instance_of(self.spec.container)
        cont = estimate_instance(frame, inst) if inst is not None else None
        if cont is None or cont.shape != "container":
            return self.fail("NO_CONTAINER", f"container '{self.spec.container}' is not in view")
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
