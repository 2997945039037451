"""Control flow without a plant: composites, decorators and logic leaves, tick by tick."""

from __future__ import annotations

import bt_manip
from bt_manip.runner import run_task


def run(write_task, tree: str, **kw):
    p = write_task(f"task: t\nmax_sim_time_s: {kw.get('limit', 10)}\ntree:\n" + tree)
    return run_task(bt_manip.load_task(p))


def test_sequence_success_and_failure(write_task):
    r = run(write_task, "  sequence: [success, success]\n")
    assert (r["status"], r["exit_code"], r["ticks"]) == ("SUCCESS", 0, 1)
    r = run(write_task, "  sequence: [success, {failure: {reason: BROKEN}}, success]\n")
    assert (r["status"], r["exit_code"]) == ("FAILURE", 1)
    assert r["failure"]["reason"] == "BROKEN"
    assert r["failure"]["node"] == "tree.sequence[1].failure"


def test_selector_falls_back(write_task):
    r = run(write_task, "  selector: [failure, failure, success]\n")
    assert r["status"] == "SUCCESS"
    assert [f["node"] for f in r["failures"]] == ["tree.selector[0].failure", "tree.selector[1].failure"]


def test_retry_counts_attempts(write_task):
    r = run(write_task, "  retry: {attempts: 3, child: failure}\n")
    assert r["status"] == "FAILURE"
    assert len(r["failures"]) == 3


def test_inverter(write_task):
    assert run(write_task, "  inverter: {child: failure}\n")["status"] == "SUCCESS"
    assert run(write_task, "  inverter: {child: success}\n")["status"] == "FAILURE"


def test_timeout_on_sim_time(write_task):
    p = write_task("task: t\ntick_hz: 10\ntree:\n  timeout: {duration_s: 1.5, child: running}\n")
    r = run_task(bt_manip.load_task(p))
    assert r["status"] == "FAILURE"
    assert r["failure"]["reason"] == "TIMEOUT"
    # 10 Hz ticks: the child runs at t = 0.0 .. 1.4, the tick at t = 1.5 times out.
    assert r["ticks"] == 16
    assert abs(r["sim_time_s"] - 1.5) < 1e-9


def test_parallel_policies(write_task):
    assert run(write_task, "  parallel: {policy: success_on_one, children: [running, success]}\n")["status"] == "SUCCESS"
    r = run(write_task, "  parallel: {policy: success_on_all, children: [running, success]}\n", limit=1)
    assert r["status"] == "TIMEOUT" and r["failure"]["reason"] == "SIM_TIME_LIMIT"
    assert run(write_task, "  parallel: {children: [running, failure]}\n")["status"] == "FAILURE"


def test_sim_time_limit(write_task):
    r = run(write_task, "  running: {}\n", limit=2)
    assert r["status"] == "TIMEOUT"
    assert r["exit_code"] == 1
    assert abs(r["sim_time_s"] - 2.0) < 1e-6


def test_motion_leaves_are_wrapped_in_safety(write_task):
    p = write_task("""\
        task: t
        scene: {SIM}/table_cup.yaml
        tree:
          sequence:
            - detect_object: {target: cup, output: "{cup}"}
            - lift: {height_m: 0.1}
        """)
    tree = bt_manip.build_tree(bt_manip.load_task(p))
    seq = tree.root
    assert [c.bt_kind for c in seq.children] == ["detect_object", "safety"]
    assert seq.children[1].children[0].bt_kind == "lift"


def test_final_tree_shows_nodes_the_last_pass_did_not_reach_as_not_run():
    """py_trees keeps the status of an earlier pass on a child that the last pass did not reach
    (a retried selector's fallback that failed the first time: the run succeeded, yet the fallback
    was printed [FAIL] with its failure reason); the final tree shows it as not
    run, its old status in brackets, and the reached ones as they are."""
    import py_trees
    from py_trees.common import Status

    from bt_manip.views import status_tree

    flaky = py_trees.behaviours.StatusQueue("flaky", queue=[Status.FAILURE], eventually=Status.SUCCESS)
    fallback = py_trees.behaviours.Failure("fallback")
    from bt_manip.control.composites import ReasonSelector

    # The selector of a task's `selector: {on_failure: [...]}`.
    sel = ReasonSelector("sel", memory=True, children=[flaky, fallback], reasons=("FAILURE",))
    sel.tick_once()  # first pass: flaky fails, the fallback fails too
    assert (sel.status, fallback.status) == (Status.FAILURE, Status.FAILURE)
    sel.tick_once()  # second pass (as a retry ticks it): flaky succeeds; the fallback keeps FAILURE
    assert (sel.status, fallback.status) == (Status.SUCCESS, Status.FAILURE)
    assert status_tree(sel).splitlines() == [
        "[OK ] sel (ReasonSelector)  | child 1/2 success",
        "[OK ]   flaky (StatusQueue)",
        "[ -  ]   fallback (Failure)  (earlier: FAIL | failure)",
    ]
