"""handover on the real plant: the person's hand reaches and pulls; the robot lets go only then.

The scene's wrist sensor has 0.5 N of white noise on every axis.
"""

from __future__ import annotations

import bt_manip
from bt_manip.runner import run_task

from .conftest import SIM, TASKS


class Watch:
    """Observer: the hold flag and the fingers' grip on the cup, tick by tick."""

    def on_start(self, run):
        self.run = run
        self.hold_ticks = 0
        self.held_at_end = None
        self.hold_at_end = None
        self.noise = run.plant.wrist.noise_n

    def on_tick(self, run):
        self.hold_ticks += bool(run.plant.safety.handover_hold)

    def on_end(self, run, report):
        self.hold_at_end = run.plant.safety.handover_hold
        self.held_at_end = run.plant.grasped_body() == run.plant.objects["cup"].body


def scene_with(write_task, behaviour: str):
    text = (SIM / "table_cup_handover.yaml").read_text()
    text = text.replace("  ramp_s: [0.1, 0.6]\n", f"  ramp_s: [0.1, 0.6]\n  behaviour: {behaviour}\n")
    return write_task(text, f"handover_{behaviour}.yaml")


def short_wait(write_task):
    text = (TASKS / "handover_cup.yaml").read_text().replace("timeout_s: 20", "timeout_s: 3")
    text = text.replace("../sim/table_cup_handover.yaml", str(SIM / "table_cup_handover.yaml"))
    return bt_manip.load_task(write_task(text, "handover_short.yaml"))


def test_release_only_after_the_pull():
    w = Watch()
    r = run_task(bt_manip.load_task(TASKS / "handover_cup.yaml"), seed=1, observers=[w])
    assert w.noise == 0.5
    assert r["exit_code"] == 0, r["failure"]
    c = r["criteria"][0]["value"]
    assert c["caught"] and not c["released_before_pull"] and not c["in_fingers"]
    # Released within 50 ms + filtering of the pull crossing the threshold, never before it.
    assert 0.04 <= c["t_release_s"] - c["t_threshold_s"] <= 0.2
    assert w.hold_ticks > 10 and w.hold_at_end is False
    assert not r["safety"]["estop"]


def test_push_is_not_a_pull(write_task):
    w = Watch()
    r = run_task(short_wait(write_task), seed=1, scene=scene_with(write_task, "push"), observers=[w])
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "HANDOVER_TIMEOUT"
    assert w.held_at_end and w.hold_at_end is False  # still holding the cup; the hold is cleared


def test_nobody_takes_it(write_task):
    w = Watch()
    r = run_task(short_wait(write_task), seed=2, scene=scene_with(write_task, "idle"), observers=[w])
    assert r["exit_code"] == 1 and r["failure"]["reason"] == "HANDOVER_TIMEOUT"
    assert "nobody pulled within 3.0 s" in r["failure"]["message"]
    assert w.held_at_end and r["criteria"][0]["ok"] is False
