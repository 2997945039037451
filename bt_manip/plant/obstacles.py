"""Unmodelled obstacles: static boxes a scene puts in the world that nothing in the robot knows of.

A scene's ``obstacles:`` block lists boxes by centre and size (world metres). They collide like any
body, but they are not scene objects: tasks cannot name them, and the camera's segmentation gives
them no label, so perception and grasp planning do not see them as anything to plan around. They
stand for what a world model misses; the safety monitor's collision detection is what meets them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pybullet as p
from pydantic import Field, field_validator

from ..spec.base import Rgba, SceneM, Spec

if TYPE_CHECKING:  # pragma: no cover
    from .plant import Plant

Vec3 = tuple[SceneM, SceneM, SceneM]
#: Largest extent of an obstacle box along any axis (m).
MAX_OBSTACLE_SIZE_M = 5.0


class ObstacleSpec(Spec):
    """A fixed box."""

    name: str = Field(..., pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="Name, for events and logs.")
    center_m: Vec3 = Field(..., description="Centre of the box (world, m).")
    size_m: tuple[float, float, float] = Field(..., description="Full extents (x, y, z) in metres.")
    color_rgba: Rgba = Field((0.45, 0.45, 0.45, 1.0), description="Colour "
                                                          "(red, green, blue, alpha), each 0-1.")

    @field_validator("size_m")
    @classmethod
    def _positive(cls, v: Vec3) -> Vec3:
        if min(v) <= 0 or max(v) > MAX_OBSTACLE_SIZE_M:
            raise ValueError(f"every size must be in (0, {MAX_OBSTACLE_SIZE_M:g}] m (got {list(v)})")
        return v


def add_obstacles(plant: "Plant") -> dict[int, str]:
    """Create the scene's obstacles in ``plant``; returns body id -> name."""
    out = {}
    c = plant.client
    for o in getattr(plant.spec, "obstacles", ()) or ():
        half = [s / 2 for s in o.size_m]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=o.color_rgba, physicsClientId=c)
        out[p.createMultiBody(0, col, vis, list(o.center_m), physicsClientId=c)] = o.name
    return out
