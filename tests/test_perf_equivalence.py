"""The fast paths of per-step and planning code give the values of the code they replace.

Pure numpy, no physics: each check compares a fast path with the numpy expression it stands for,
bit for bit where it claims so; the shared grasp quality against one hull per candidate.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from bt_manip.grasping.candidates import candidates
from bt_manip.grasping.planners import quality_key
from bt_manip.grasping.quality import grasp_quality
from bt_manip.plant.geometry import SlerpPath, cross3, slerp
from bt_manip.plant.panda import _max_row_norm
from bt_manip.plant.plant import WristSensor, median_rows
from bt_manip.types import ObjectEstimate

RNG = np.random.default_rng(7)


def test_cross3_is_np_cross_bit_for_bit():
    for _ in range(2000):
        a, b = RNG.normal(size=3) * RNG.uniform(1e-3, 1e3), RNG.normal(size=3)
        assert np.array_equal(cross3(a, b), np.cross(a, b))


def test_max_row_norm_is_numpy_bit_for_bit():
    for _ in range(500):
        d = RNG.normal(size=(6, 3)) * RNG.uniform(1e-6, 1.0)
        assert _max_row_norm(d) == float(np.max(np.linalg.norm(d, axis=1)))


def test_slerp_path_is_slerp_bit_for_bit():
    for _ in range(200):
        q1, q2 = RNG.normal(size=4), RNG.normal(size=4)
        q1, q2 = q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2)
        if RNG.uniform() < 0.3:  # nearly the same orientation: the linear branch
            q2 = q1 + 1e-3 * RNG.normal(size=4)
            q2 /= np.linalg.norm(q2)
        path = SlerpPath(q1, q2)
        for u in RNG.uniform(0.0, 1.0, 5):
            assert np.array_equal(path(u), slerp(q1, q2, u))


class _Arm:
    def __init__(self):
        self.readings = []

    def wrench_raw(self):
        w = RNG.normal(size=6) * 5.0
        self.readings.append(w)
        return w


def test_wrist_ring_median_is_median_of_the_window():
    arm = _Arm()
    sensor = WristSensor(arm, window=5)
    ref = deque(maxlen=5)
    for _ in range(40):
        sensor.update()
        ref.append(arm.readings[-1])
        assert np.array_equal(sensor.filtered, median_rows(ref))


def test_turned_and_swapped_candidates_share_one_quality():
    est = ObjectEstimate(name="cup", shape="cylinder", position_m=(0.55, -0.07, 0.675), yaw_rad=0.0,
                         size_m={"radius_m": 0.035, "height_m": 0.10}, uncertainty_m=0.002,
                         source="camera", support_z_m=0.625)
    cands = candidates(est, 0.03, np.zeros(2))
    com = np.array(est.position_m)
    keys = [quality_key(c, com) for c in cands]
    assert len(cands) == 72 and len(set(keys)) == 7
    shared: dict = {}
    for c, k in zip(cands, keys):
        own = grasp_quality(c.contacts, 0.5, com, 0.05, 1.96, c.normal_uncertainty_rad)
        q = shared.setdefault(k, own)
        # One hull per configuration: a turned or swapped copy's own hull agrees to rounding.
        assert q.force_closure == own.force_closure
        assert math.isclose(q.epsilon, own.epsilon, rel_tol=1e-6, abs_tol=1e-12)
        assert math.isclose(q.grip_needed_n, own.grip_needed_n, rel_tol=1e-6)
        assert math.isclose(q.antipodal_margin_rad, own.antipodal_margin_rad, rel_tol=1e-9, abs_tol=1e-12)
