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


class Steps:
    """Observer: per physics step (after the monitor), the person's distance, the hold flag, the
    commanded speed cap, the TCP speed and whether an e-stop is latched."""

    def on_start(self, run):
        self.rows = []
        run.plant.step_hooks.append(self._step)

    def _step(self, plant):
        m = plant.safety
        self.rows.append({"t": plant.sim_time, "d": m.human_distance_m, "hold": m.handover_hold,
                          "cap": m.commanded_cap_mps, "speed": m.tcp_speed_mps, "estop": m.estopped})

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        pass


def test_the_shipped_handover_counts_no_speed_violations():
    """handover_cup at seed 0: the person pulling the cup out of the still fingers (the cup moving
    toward them at up to 0.76 m/s) and the arm's sub-2 cm/s settling right after the release are
    not counted as the robot's speed violations (both were: 1 TCP step and 4 link steps)."""
    r = run_task(bt_manip.load_task(TASKS / "handover_cup.yaml"), seed=0)
    assert r["exit_code"] == 0, r["failure"]
    s = r["safety"]
    assert s["speed_violation_steps"] == 0 and s["link_speed_violation_steps"] == 0
    assert s["min_human_distance_m"] < 0.05  # the hand did come close
    stop = next(e for e in s["events"] if e["kind"] == "protective_stop")
    assert stop["detail"] == "handover partner's hand to panda_leftfinger", stop


def test_after_the_release_a_hand_inside_the_estop_distance_is_a_protective_stop(write_task):
    """With estop_distance_m 0.15, the hand that has just taken the cup is 0.084 m from the fingers at
    the release: the arm stays held still (cap 0, TCP under 2 cm/s) and protective-stops, without a
    latched e-stop, until the hand is away; then it backs off and goes home."""
    from bt_manip.safety.monitor import HOLD_STILL_MPS

    text = (TASKS / "handover_cup.yaml").read_text()
    text = text.replace("safety: {max_force_n: 40}", "safety: {max_force_n: 40, estop_distance_m: 0.15}")
    text = text.replace("../sim/table_cup_handover.yaml", str(SIM / "table_cup_handover.yaml"))
    steps = Steps()
    r = run_task(bt_manip.load_task(write_task(text, "handover_estop15.yaml")), seed=0, observers=[steps])
    assert r["exit_code"] == 0, r["failure"]
    s = r["safety"]
    assert not s["estop"] and all(e["kind"] != "estop" for e in s["events"])
    released = max(i for i, row in enumerate(steps.rows) if row["hold"]) + 1
    inside = [row for row in steps.rows[released:] if row["d"] is not None and row["d"] < 0.15]
    assert len(inside) > 20  # 34 steps measured (0.14 s)
    assert all(row["cap"] == 0.0 and row["speed"] < HOLD_STILL_MPS and not row["estop"] for row in inside)
    stop = next(e for e in s["events"] if e["kind"] == "protective_stop")
    assert stop["value"] < 0.15 and stop["node"].endswith("handover")
    assert abs(stop["sim_time_s"] - steps.rows[released]["t"]) < 0.01  # from the release on
    assert s["speed_violation_steps"] == 0 and s["link_speed_violation_steps"] == 0
