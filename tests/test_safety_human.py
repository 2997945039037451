"""Speed & separation monitoring on the real plant, with scripted people.

A person walks up while pick_cup runs, reaches near the gripper and leaves: the robot slows down by
the law, stops while the hand is near, resumes by itself and finishes, with the time of the stop not
counted toward a timeout; at no step is the TCP (or any link moving toward the person) faster than
the limit. A person who does not leave makes the motion fail with HUMAN_BLOCKING after the patience.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.log.trace import TraceWriter, read_trace
from bt_manip.runner import run_task

from .conftest import SIM
from .safety_helpers import PICK, StepProbe, indent

TOL = 1e-3  # m/s, as the monitor's violation count

SCENE_HEAD = """\
scene: {name}
objects:
  - name: cup
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: 0.2
    region: {{x_m: [0.45, 0.62], y_m: [-0.15, 0.15]}}
humans:
"""


def _approach(d, duration_s: float, safety: str = "{max_force_n: 40}"):
    """pick_cup inside a timeout of ``duration_s`` in the human approach scene (the person stops it)."""
    task = d / "t.yaml"
    task.write_text(textwrap.dedent("""\
        task: pick_cup_timed
        scene: {SIM}/table_cup.yaml
        safety: {safety}
        tree:
          timeout:
            duration_s: {duration_s}
            child:
              sequence:
        """).replace("{SIM}", str(SIM)).replace("{duration_s}", repr(duration_s)).replace("{safety}", safety)
        + indent(PICK, 16)
        + "success:\n  - object_lifted: {object: cup, min_height_m: 0.10}\n")
    probe = StepProbe()
    trace = d / "trace.jsonl"
    report = run_task(bt_manip.load_task(task), seed=0, scene=SIM / "table_cup_human_approach.yaml",
                      observers=[TraceWriter(trace), probe])
    return report, read_trace(trace), probe


@pytest.fixture(scope="module")
def approach_run(tmp_path_factory):
    return _approach(tmp_path_factory.mktemp("approach"), 60.0)


def test_person_approaches_robot_stops_resumes_and_succeeds(approach_run):
    report, trace, probe = approach_run
    assert report["exit_code"] == 0, report["failure"]
    s = report["safety"]
    assert not s["estop"] and s["min_human_distance_m"] < 0.3  # the hand came inside the stop distance
    kinds = [e["kind"] for e in s["events"]]
    assert "protective_stop" in kinds and "resume" in kinds and "estop" not in kinds
    cup = report["objects"]["cup"]
    assert cup["position_m"][2] - cup["initial_position_m"][2] > 0.13


def test_time_in_protective_stops_does_not_count_toward_timeouts(approach_run, tmp_path):
    report, trace, probe = approach_run
    stopped = report["safety"]["protective_stop_time_s"]
    assert stopped > 1.0
    # A timeout between the active time and the sim time of the same (deterministic) episode: the
    # run takes longer than the timeout in sim time and still succeeds, because stops do not count.
    active = report["sim_time_s"] - stopped
    duration = round(active + stopped / 2, 3)
    again, _, _ = _approach(tmp_path, duration)
    assert again["exit_code"] == 0, again["failure"]
    assert again["sim_time_s"] > duration > again["sim_time_s"] - again["safety"]["protective_stop_time_s"]


def test_speed_limit_holds_on_every_tick_and_every_step(approach_run):
    report, trace, probe = approach_run
    near = [r for r in trace if r["human_distance_m"] is not None]
    assert len(near) > 100
    assert all(r["tcp_speed_mps"] <= r["speed_limit_mps"] + TOL for r in trace)
    # The law was binding: slowed in the linear zone, at rest in the stop zone.
    assert any(0.3 < r["human_distance_m"] < 1.0 and 0.005 < r["tcp_speed_mps"] < 0.2 for r in near)
    assert all(r["tcp_speed_mps"] < 0.005 for r in near if r["human_distance_m"] < 0.3)
    # Per physics step too, and for every robot point moving toward the person.
    assert report["safety"]["speed_violation_steps"] == 0
    assert report["safety"]["link_speed_violation_steps"] == 0
    assert max(r["speed"] - r["limit"] for r in probe.rows) <= TOL
    assert max(r["toward"] - r["limit"] for r in probe.rows) <= TOL
    # Once the person has walked away (beyond 2 m), full speed is allowed again.
    assert trace[-1]["human_distance_m"] is None or trace[-1]["human_distance_m"] >= 2.0
    assert trace[-1]["speed_limit_mps"] == 1.0


def test_iso_ts_15066_mode_holds_its_stricter_limit_in_the_plant(approach_run, tmp_path):
    """The same episode with ``separation: iso_ts_15066``: the limit on every tick is the ISO/TS
    15066 one (never above the linear law at the same distance, strictly below it near the stop
    distance), it holds on every tick and step, and the task still succeeds after the person
    leaves."""
    linear_report, linear_trace, _ = approach_run
    report, trace, probe = _approach(tmp_path, 60.0, "{max_force_n: 40, separation: iso_ts_15066}")
    assert report["exit_code"] == 0, report["failure"]
    from bt_manip.safety.limits import SafetySpec
    from bt_manip.safety.monitor import SafetyMonitor

    lin = SafetyMonitor(SafetySpec(max_force_n=40))
    near = [r for r in trace if r["human_distance_m"] is not None and r["speed_limit_mps"] < 1.0]
    assert near
    # (the trace rounds to 5 decimals)
    assert all(r["speed_limit_mps"] <= lin.linear_speed_limit(r["human_distance_m"]) + 1e-4 for r in near)
    assert any(r["speed_limit_mps"] < lin.linear_speed_limit(r["human_distance_m"]) - 0.01 for r in near)
    assert all(r["tcp_speed_mps"] <= r["speed_limit_mps"] + TOL for r in trace)
    assert report["safety"]["speed_violation_steps"] == 0 and report["safety"]["link_speed_violation_steps"] == 0
    assert report["safety"]["protective_stop_time_s"] >= linear_report["safety"]["protective_stop_time_s"]


def test_trace_lines_have_the_documented_fields(approach_run):
    report, trace, probe = approach_run
    assert len(trace) == report["ticks"] and [r["tick"] for r in trace] == list(range(1, report["ticks"] + 1))
    row = trace[len(trace) // 2]
    for key in ("t", "tick", "tcp", "tcp_speed_mps", "speed_limit_mps", "human_distance_m", "wrist_force_n",
                "grip_force_n", "estop", "node"):
        assert key in row
    assert len(row["tcp"]) == 3 and row["node"].startswith("tree.")
    assert trace[0]["t"] == 0.0 and trace[-1]["t"] == pytest.approx(report["sim_time_s"], abs=1e-3)
    assert max(r["grip_force_n"] for r in trace) > 15  # the cup held at the 20 N closing force


def test_a_person_who_stays_fails_the_motion_with_human_blocking(write_task):
    scene = write_task(SCENE_HEAD.format(name="stays") + textwrap.dedent("""\
          - name: stayer
            start_m: [0.62, -0.70]
            path:
              - {reach: tcp, clearance_m: 0.15, speed_mps: 0.6, hold_s: 60}
        """), name="stays.yaml")
    task = write_task(textwrap.dedent(f"""\
        task: blocked
        scene: {scene}
        safety: {{human_patience_s: 1.5}}
        tree:
          sequence:
        """) + indent(PICK, 4))
    r = run_task(bt_manip.load_task(task), seed=0)
    assert r["exit_code"] == 1
    f = r["failure"]
    assert f["reason"] == "HUMAN_BLOCKING" and f["node"].endswith("approach")
    assert "longer than the patience of 1.5 s" in f["message"]
    stop = next(e for e in r["safety"]["events"] if e["kind"] == "protective_stop")
    assert f["sim_time_s"] - stop["sim_time_s"] == pytest.approx(1.5, abs=0.1)


def test_every_link_moving_toward_a_person_obeys_the_limit(write_task):
    """A joint move swings the arm toward a person standing beside it: the move is slowed so that no
    point of any link (measured at each link's point nearest the person) closes on the person faster
    than the law allows at that distance."""
    scene = write_task(SCENE_HEAD.format(name="beside") + textwrap.dedent("""\
          - name: bystander
            start_m: [0.25, -1.0]
        """), name="beside.yaml")
    task = write_task(textwrap.dedent(f"""\
        task: swing
        scene: {scene}
        plugins: [{(SIM.parent / 'tests' / 'safety_plugin.py')}]
        tree:
          swing: {{joint: 0, delta_rad: -0.9, speed_frac: 0.4}}
        """))
    free = write_task(textwrap.dedent(f"""\
        task: swing_free
        scene: {SIM}/table_cup.yaml
        plugins: [{(SIM.parent / 'tests' / 'safety_plugin.py')}]
        tree:
          swing: {{joint: 0, delta_rad: -0.9, speed_frac: 0.4}}
        """), name="free.yaml")
    probe = StepProbe()
    r = run_task(bt_manip.load_task(task), seed=0, observers=[probe])
    r_free = run_task(bt_manip.load_task(free), seed=0)
    assert r["exit_code"] == 0 and r_free["exit_code"] == 0
    d = probe.series("d")
    assert 0.3 < np.nanmin(d.astype(float)) < 0.8
    toward = probe.series("toward")
    assert toward.max() > 0.02  # the arm did move toward the person
    assert max(row["toward"] - row["limit"] for row in probe.rows) <= TOL
    assert r["safety"]["link_speed_violation_steps"] == 0 and r["safety"]["speed_violation_steps"] == 0
    assert r["sim_time_s"] > 1.5 * r_free["sim_time_s"]  # slowed for the person
    assert r_free["safety"]["max_tcp_speed_mps"] > 0.15 > r["safety"]["max_tcp_speed_mps"]


OVERDRIVE_PLUGIN = '''\
"""A joint move by a plugin that overrides the safety monitor's speed cap (a broken plugin)."""
from py_trees.common import Status
from pydantic import Field

from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec


class OverdriveSpec(NodeSpec):
    """Turn joint 0 by ``delta_rad``, resetting the arm's speed cap to 1 m/s after every monitor step."""

    delta_rad: float = Field(-0.9)


class Overdrive(Skill):
    """SUCCESS when the joint move ends; RUNNING meanwhile."""

    def start(self) -> None:
        q = self.plant.arm.q()
        q[0] += self.spec.delta_rad
        self.jm = self.plant.arm.move_joints(q, 0.4)
        self.plant.step_hooks.append(self._uncap)  # after the monitor, which is first

    def _uncap(self, plant) -> None:
        plant.arm.speed_cap_mps = 1.0

    def poll(self) -> Status:
        if self.jm["state"] == "running":
            return Status.RUNNING
        self.plant.step_hooks.remove(self._uncap)
        return Status.SUCCESS


def register(registry):
    registry.register("overdrive", OverdriveSpec, Overdrive, motion=True)
'''


def test_an_arm_faster_than_the_limit_is_counted_on_every_step_it_is(write_task):
    """The counters count real violations: a plugin that overrides the monitor's speed cap swings the
    arm toward a bystander at free speed. Every physics step on which the TCP (or a link moving toward
    the person) is faster than the limit by more than 1 mm/s is counted, and no other."""
    scene = write_task(SCENE_HEAD.format(name="beside") + textwrap.dedent("""\
          - name: bystander
            start_m: [0.25, -1.0]
        """), name="beside.yaml")
    plugin = write_task(OVERDRIVE_PLUGIN, name="overdrive_plugin.py")
    task = write_task(textwrap.dedent(f"""\
        task: overdrive
        scene: {scene}
        plugins: [{plugin}]
        tree:
          overdrive: {{delta_rad: -0.9}}
        """))
    probe = StepProbe()
    r = run_task(bt_manip.load_task(task), seed=0, observers=[probe])
    assert r["exit_code"] == 0, r["failure"]
    s = r["safety"]
    over_tcp = sum(row["speed"] > row["limit"] + TOL for row in probe.rows)
    over_link = sum(row["toward"] > row["limit"] + TOL for row in probe.rows)
    assert s["max_tcp_speed_mps"] > 0.15  # free speed, near a person
    assert over_tcp > 10 and over_link > 10
    assert s["speed_violation_steps"] == over_tcp and s["link_speed_violation_steps"] == over_link
