"""``wipe``: sweep the TCP in a zigzag over a rectangle of the table, at a height and a speed.

An example plugin. A task loads it with ``plugins: [../plugins/wipe.py]`` (the path is relative to
the task file); :func:`register` adds the kind ``wipe`` through the same
``registry.register(...)`` call that the built-in skills use. As a motion node it runs under a
Safety decorator like every built-in motion.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from py_trees.common import Status
from pydantic import Field, model_validator

from bt_manip import NodeSpec
from bt_manip.plant.geometry import top_down_quat
from bt_manip.skills.motion import MotionSkill

#: Most strokes one wipe may plan.
MAX_STROKES = 40


class WipeSpec(NodeSpec):
    """Sweep the TCP over the table rectangle ``x_m`` x ``y_m`` in strokes ``spacing_m`` apart."""

    x_m: tuple[float, float] = Field(..., description="[low, high] x range of the rectangle (m, world); strokes run along x.")
    y_m: tuple[float, float] = Field(..., description="[low, high] y range of the rectangle (m, world).")
    height_m: float = Field(0.03, ge=0.01, le=0.30, description="TCP height above the table top while sweeping (m).")
    speed_mps: float = Field(0.10, gt=0, le=0.25, description="Sweep speed along the strokes (m/s).")
    spacing_m: float = Field(0.04, ge=0.01, le=0.20, description="Distance between neighbouring strokes (m).")
    clearance_m: float = Field(0.08, ge=0.0, le=0.30, description="Height above the sweep at which the TCP arrives and leaves (m).")
    closing_yaw_rad: float = Field(0.0, ge=-math.pi, le=math.pi,
                                   description="Direction the fingers close along (rad); 0 keeps the hand's long side along x.")

    @model_validator(mode="after")
    def _rectangle(self) -> "WipeSpec":
        for name, (lo, hi) in (("x_m", self.x_m), ("y_m", self.y_m)):
            if not lo < hi:
                raise ValueError(f"{name}: low {lo} must be below high {hi}")
            if hi - lo > 0.6:
                raise ValueError(f"{name}: the rectangle is {hi - lo:.2f} m wide; at most 0.6 m")
        n = self.strokes()
        if n > MAX_STROKES:
            raise ValueError(f"{n} strokes at spacing_m {self.spacing_m} m; at most {MAX_STROKES} "
                             "(increase spacing_m or shrink y_m)")
        return self

    def strokes(self) -> int:
        return int(math.ceil((self.y_m[1] - self.y_m[0]) / self.spacing_m - 1e-9)) + 1


class Wipe(MotionSkill):
    """Zigzag over the rectangle: down to ``height_m``, strokes along x stepping in y, then up.

    SUCCESS when the last stroke is done and the TCP is back at ``clearance_m`` above it; FAILURE
    with ``IK_UNREACHABLE`` when a corner of the rectangle is out of reach at that height (nothing
    moves), ``TRACKING`` when the arm cannot follow; RUNNING while moving, with the stroke number
    and the metres swept in the feedback.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("IK_UNREACHABLE", "TRACKING")

    def plan(self) -> None:
        s = self.spec
        z = self.plant.table_top_z + s.height_m
        orn = top_down_quat(s.closing_yaw_rad)
        n = s.strokes()
        ys = np.linspace(s.y_m[0], s.y_m[1], n)
        for corner in ((s.x_m[0], s.y_m[0]), (s.x_m[1], s.y_m[0]), (s.x_m[0], s.y_m[1]), (s.x_m[1], s.y_m[1])):
            if not self.check_reachable("wipe corner", np.array([corner[0], corner[1], z]), orn):
                return
        up = z + s.clearance_m
        travel = max(0.25, s.speed_mps)
        x0, x1 = s.x_m
        self.phases = [("to start", np.array([x0, ys[0], up]), orn, travel),
                       ("down", np.array([x0, ys[0], z]), orn, min(0.05, s.speed_mps))]
        x = x0
        for i, y in enumerate(ys):
            if i > 0:
                self.phases.append((f"step {i}/{n - 1}", np.array([x, y, z]), orn, s.speed_mps))
            x = x1 if x == x0 else x0
            self.phases.append((f"stroke {i + 1}/{n}", np.array([x, y, z]), orn, s.speed_mps))
        self.phases.append(("up", np.array([x, ys[-1], up]), orn, min(0.10, travel)))
        self.n_strokes = n
        self.swept_m = 0.0
        self.done_strokes = 0

    def on_phase_done(self, label: str):
        if label.startswith("stroke"):
            self.done_strokes += 1
            self.swept_m += self.spec.x_m[1] - self.spec.x_m[0]
        return None

    def on_finished(self) -> Status:
        s = self.spec
        area = (s.x_m[1] - s.x_m[0]) * (s.y_m[1] - s.y_m[0])
        self.feedback_message = (f"wiped {area:.3f} m^2 [{self.done_strokes}/{self.n_strokes} strokes, "
                                 f"{self.swept_m:.2f} m swept at {s.height_m:.3f} m]")
        return Status.SUCCESS


def register(registry) -> None:
    """Add ``wipe`` (a motion node: the builder wraps it in a Safety decorator)."""
    registry.register("wipe", WipeSpec, Wipe, motion=True)
