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


def test_a_firmly_held_cup_turned_toward_the_person_is_still_held(write_task):
    """A rubbery cup (friction 3) does not slide in the fingers while handover turns the hand to face
    the pull; Bullet keeps such persisting contacts' normals as they were made, so they fall behind
    the turning hand. The grasp check asks afresh then: the cup is held all the way (nobody pulls,
    so HANDOVER_TIMEOUT with the cup still in the hand), not reported as SLIPPED on the way."""
    scene = write_task("""\
        scene: s
        objects:
          - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.1, mass_kg: 0.2,
             friction: 3.0, position_m: [0.5, 0.0]}
        """, "scene.yaml")
    for pull in ("[0, 1, 0]", "[0, -1, 0]"):  # the hand turns a quarter turn one way or the other
        w = Watch()
        r = run_task(bt_manip.load_task(write_task(f"""\
            task: t
            scene: {scene}
            tree:
              sequence:
                - detect_object: {{target: cup, output: "{{cup}}"}}
                - plan_grasp:    {{object: "{{cup}}", output: "{{grasps}}"}}
                - approach:      {{grasp: "{{grasps}}", chosen: "{{grasp}}"}}
                - close_gripper: {{}}
                - lift:          {{height_m: 0.1}}
                - handover:      {{grasp: "{{grasp}}", position_m: [0.45, 0.1, 0.85], pull_direction: {pull},
                                   timeout_s: 0.5}}
            """)), observers=[w])
        assert r["exit_code"] == 1 and r["failure"]["reason"] == "HANDOVER_TIMEOUT", (pull, r["failure"])
        assert r["failure"]["message"].endswith("still holding cup")
        assert w.held_at_end
        cup = r["objects"]["cup"]
        assert cup["position_m"][2] > 0.8  # held out at the handover pose, 0.85 m up
