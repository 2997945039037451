"""The tasks of this issue end to end on the real plant, one decisive episode each."""

from __future__ import annotations

import math

import bt_manip
from bt_manip.runner import run_task

from .conftest import TASKS


def test_pick_mug_by_its_handle():
    r = run_task(bt_manip.load_task(TASKS / "pick_mug.yaml"), seed=3)
    assert r["exit_code"] == 0, r["failure"]
    v = r["criteria"][0]["value"]
    assert v["held"] and v["rise_m"] > 0.09
    x, y, _, _ = r["objects"]["mug"]["orientation_xyzw"]
    assert math.degrees(math.acos(1 - 2 * (x * x + y * y))) < 5  # hanging level off its handle


def test_clear_table_puts_everything_in_the_tray():
    r = run_task(bt_manip.load_task(TASKS / "clear_table.yaml"), seed=1)
    assert r["exit_code"] == 0, r["failure"]
    assert sorted(r["criteria"][0]["value"]["inside"]) == ["bottle", "box", "cup"]
    # Three rounds put one object away each (NEXT_OBJECT), the fourth sees none left.
    assert [f["reason"] for f in r["failures"]].count("NEXT_OBJECT") == 3
    assert r["failures"][-1]["reason"] == "NO_OBJECT"
    assert not r["safety"]["estop"]
