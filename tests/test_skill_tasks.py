"""The tasks of this issue end to end on the real plant, one decisive episode each."""

from __future__ import annotations

import math

import numpy as np

import bt_manip
from bt_manip.plant.panda import Q_HOME
from bt_manip.runner import run_task

from .conftest import TASKS


def test_pick_mug_by_its_handle():
    r = run_task(bt_manip.load_task(TASKS / "pick_mug.yaml"), seed=3)
    assert r["exit_code"] == 0, r["failure"]
    v = r["criteria"][0]["value"]
    assert v["held"] and v["rise_m"] > 0.09
    x, y, _, _ = r["objects"]["mug"]["orientation_xyzw"]
    assert math.degrees(math.acos(1 - 2 * (x * x + y * y))) < 5  # hanging level off its handle


class ElbowDrift:
    """Observer: the largest distance (rad) of the redundant joints 1, 3, 5 from the home posture."""

    def on_start(self, run):
        self.arm, self.max_rad = run.plant.arm, 0.0

    def on_tick(self, run):
        q = self.arm.q()
        self.max_rad = max(self.max_rad, float(np.abs(q - np.array(Q_HOME))[[0, 2, 4]].max()))

    def on_end(self, run, report):
        pass


def test_clear_table_puts_everything_in_the_tray():
    drift = ElbowDrift()
    r = run_task(bt_manip.load_task(TASKS / "clear_table.yaml"), seed=0, observers=[drift])
    assert r["exit_code"] == 0, r["failure"]
    assert sorted(r["criteria"][0]["value"]["inside"]) == ["bottle", "box", "cup"]
    # Three rounds put one object away each (NEXT_OBJECT), the fourth sees none left.
    assert [f["reason"] for f in r["failures"]].count("NEXT_OBJECT") == 3
    assert r["failures"][-1]["reason"] == "NO_OBJECT"
    assert not r["safety"]["estop"]
    # The IK's null-space pull toward the home posture keeps the elbow from drifting over the
    # rounds (seed 0: 0.79 rad; 2.46 rad without it, a forearm low over the tray).
    assert drift.max_rad < 1.2
