"""Waiting: human_clear before the first physics step, human_clear {for_s}, wait_until, and retry
and repeat without an attempt cap; on the real plant where a person is involved."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import bt_manip
from bt_manip.errors import TaskError
from bt_manip.runner import run_task

from .conftest import SIM, TASKS


def _load(tmp_path, text: str):
    p = tmp_path / "t.yaml"
    p.write_text(textwrap.dedent(text).replace("{SIM}", str(SIM)))
    return bt_manip.load_task(p)


class _Samples:
    """Per tick: sim time, nearest person (m), TCP position, the active leaf."""

    def __init__(self):
        self.rows = []

    def on_start(self, run):
        pass

    def on_tick(self, run):
        pos, _ = run.plant.arm.tcp_pose()
        tip = run.tree.tip()
        self.rows.append((run.sim_time, run.plant.safety.human_distance_m, np.array(pos),
                          getattr(tip, "bt_kind", None)))

    def on_end(self, run, report):
        pass


def test_human_clear_on_the_first_tick_sees_the_person(tmp_path):
    # The person stands 0.42 m from the arm at t = 0, before any physics step has run.
    spec = _load(tmp_path, "task: t\nscene: {SIM}/table_cup_person_leaves.yaml\n"
                           "tree: {human_clear: {min_distance_m: 0.5}}\n")
    r = run_task(spec, seed=0)
    assert r["exit_code"] == 1 and r["ticks"] == 1
    assert r["failure"]["reason"] == "HUMAN_NEAR"
    assert "0.418 m from the robot" in r["failure"]["message"]


def test_human_clear_for_s_waits_for_the_person_to_leave(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_cup_person_leaves.yaml
        tree:
          sequence:
            - human_clear: {min_distance_m: 0.8, for_s: 1.5, timeout_s: 20}
            - success: {name: after}
        """)
    obs = _Samples()
    r = run_task(spec, seed=1, observers=[obs])
    assert r["exit_code"] == 0
    clear = [t for t, d, _, _ in obs.rows if d is None or d >= 0.8]
    first_clear = clear[0]
    # SUCCESS 1.5 s after the person first measured beyond 0.8 m, not before.
    assert r["sim_time_s"] == pytest.approx(first_clear + 1.5, abs=0.05)
    assert first_clear > 3.0  # the person waits 3-4 s before leaving


def test_human_clear_for_s_times_out_with_a_reason(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        scene: {SIM}/table_cup_person_leaves.yaml
        tree: {human_clear: {min_distance_m: 0.8, for_s: 1.0, timeout_s: 2.0}}
        """)
    r = run_task(spec, seed=0)
    assert r["exit_code"] == 1
    assert r["failure"]["reason"] == "HUMAN_NEAR"
    assert "not clear for 1.00 s within 2.0 s" in r["failure"]["message"]
    assert r["sim_time_s"] == pytest.approx(2.0, abs=0.05)


def test_wait_for_person_task_moves_only_after_the_person_left():
    spec = bt_manip.load_task(TASKS / "wait_for_person.yaml")
    obs = _Samples()
    r = run_task(spec, seed=0, observers=[obs])
    assert r["exit_code"] == 0, r.get("failure")
    assert r["criteria"][0]["ok"]
    start = obs.rows[0][2]
    moved = [t for t, _, pos, _ in obs.rows if np.linalg.norm(pos - start) > 0.002]
    near = [t for t, d, _, _ in obs.rows if d is not None and d < 0.8]
    assert near and moved
    assert moved[0] > near[-1] + 1.0  # held 1 s clear before anything moved
    assert r["safety"]["min_human_distance_m"] == pytest.approx(0.418, abs=0.01)


def test_wait_until_holds_for_s_and_times_out_with_its_reason(tmp_path):
    ok = _load(tmp_path, """\
        task: t
        blackboard: {door: open}
        tree:
          wait_until: {condition: {check: {key: "{door}", value: open}}, for_s: 0.5, timeout_s: 5}
        """)
    r = run_task(ok)
    assert r["exit_code"] == 0
    assert r["sim_time_s"] == pytest.approx(0.5, abs=0.04)
    bad = _load(tmp_path, """\
        task: t
        blackboard: {door: shut}
        tree:
          wait_until: {condition: {check: {key: "{door}", value: open}}, for_s: 0.5, timeout_s: 3, reason: DOOR_SHUT}
        """)
    r = run_task(bad)
    assert r["exit_code"] == 1
    assert r["failure"]["reason"] == "DOOR_SHUT"
    assert "did not hold for 0.50 s within 3.0 s; last: CHECK_FAILED" in r["failure"]["message"]
    assert r["sim_time_s"] == pytest.approx(3.0, abs=0.04)


def test_wait_until_refuses_a_timeout_shorter_than_the_hold_and_a_motion(tmp_path):
    with pytest.raises(TaskError) as e:
        _load(tmp_path, """\
            task: t
            scene: {SIM}/table_cup.yaml
            tree:
              sequence:
                - wait_until: {condition: {human_clear: {}}, for_s: 5, timeout_s: 2}
                - wait_until: {condition: {lift: {height_m: 0.1}}}
            """)
    text = str(e.value)
    assert "timeout_s 2.0 s is shorter than for_s 5.0 s" in text
    assert "the condition of wait_until must not move the robot ('lift'" in text


def test_retry_and_repeat_have_no_attempt_cap(tmp_path):
    spec = _load(tmp_path, """\
        task: t
        blackboard: {n: 0}
        tree:
          sequence:
            - repeat: {count: 2000, child: {success: {}}}
            - timeout:
                duration_s: 50
                child: {retry: {attempts: 1000000, child: {check: {key: "{n}", value: 1}}}}
        """)
    r = run_task(spec)
    assert r["exit_code"] == 1
    assert r["failure"]["reason"] == "TIMEOUT"
    # 2000 repetitions, then 50 s of attempts: one per tick at 30 Hz, far past the old 1000.
    assert r["ticks"] > 2000 + 1400
