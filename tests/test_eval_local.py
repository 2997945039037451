"""``bt eval`` on the local backend: determinism across workers, reproduction with bt-run, failure
breakdown, exceptions and worker crashes, exit codes, recordings."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from bt_manip.cli.main import main
from bt_manip.eval import evaluate, wilson
from bt_manip.eval.episode import run_episode

from .conftest import TASKS, run_cli

PICK = TASKS / "pick_cup.yaml"

#: Closing the gripper in free air: every episode fails with NO_CONTACT, quickly.
GRIP_NOTHING = """\
task: grip_nothing
scene: {SIM}/table_cup.yaml
tree:
  sequence:
    - close_gripper: {max_force_n: 20}
"""


def _det(report: dict) -> list[dict]:
    """The rows without wall times: what must not depend on workers, backend or repeat."""
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in report["per_episode"]]


@pytest.fixture(scope="module")
def pick_evals():
    one = evaluate(PICK, 4, seed=10, workers=1)
    two = evaluate(PICK, 4, seed=10, workers=2)
    again = evaluate(PICK, 4, seed=10, workers=2)
    return one, two, again


def test_identical_across_worker_counts_and_repeats(pick_evals):
    one, two, again = pick_evals
    assert [r["seed"] for r in one["per_episode"]] == [10, 11, 12, 13]
    assert _det(one) == _det(two) == _det(again)
    for key in ("episodes", "successes", "success_rate", "wilson95", "failures_by_reason"):
        assert one[key] == two[key] == again[key]
    assert one["workers"] == 1 and two["workers"] == 2
    # the seeds really randomise the scene: four different cup positions
    cups = {tuple(r["objects"]["cup"]["position_m"]) for r in one["per_episode"]}
    assert len(cups) == 4
    # and the episodes really ran: the cup was lifted in each successful one
    for r in one["per_episode"]:
        if r["success"]:
            assert r["objects"]["cup"]["position_m"][2] > 0.625 + 0.05 + 0.10
            assert r["sim_time_s"] > 1.0 and r["ticks"] > 30
    assert one["successes"] == sum(r["success"] for r in one["per_episode"])
    assert one["wilson95"] == [round(x, 6) for x in wilson(one["successes"], 4)]


def test_bt_run_reproduces_an_episode(pick_evals, tmp_path):
    row = pick_evals[0]["per_episode"][2]
    out = tmp_path / "r.json"
    proc = run_cli("run", str(PICK), "--seed", str(row["seed"]), "--report", str(out), "--no-log", "--quiet")
    assert proc.returncode == row["exit_code"], proc.stderr
    rep = json.loads(out.read_text())
    assert rep["seed"] == row["seed"]
    assert rep["sim_time_s"] == row["sim_time_s"] and rep["ticks"] == row["ticks"]
    assert rep["safety"]["peak_force_n"] == row["peak_force_n"]
    for name, pose in row["objects"].items():
        assert rep["objects"][name]["position_m"] == pose["position_m"]
        assert rep["objects"][name]["orientation_xyzw"] == pose["orientation_xyzw"]


def test_failure_reason_in_breakdown_and_exit_codes(write_task, tmp_path):
    task = write_task(GRIP_NOTHING)
    out = tmp_path / "eval.json"
    rec = tmp_path / "rec"
    proc = run_cli("eval", str(task), "--episodes", "2", "--workers", "2", "--seed", "5",
                   "--report", str(out), "--quiet", "--record-dir", str(rec))
    assert proc.returncode == 0, proc.stderr  # the evaluation completed; the rate does not matter
    # By default the recordings of the failed episodes are kept, one per episode.
    assert len(list(rec.glob("*.rrd"))) == 2
    rep = json.loads(out.read_text())
    assert rep["episodes"] == 2 and rep["successes"] == 0 and rep["success_rate"] == 0.0
    assert rep["failures_by_reason"] == {"NO_CONTACT": 2}
    assert rep["failure_seeds"] == {"NO_CONTACT": [5, 6]}
    for r in rep["per_episode"]:
        assert r["reason"] == "NO_CONTACT" and r["exit_code"] == 1 and not r["estop"]
        assert "close_gripper" in r["node"] and "without" in r["message"]
    assert "NO_CONTACT 2 (seeds 5, 6)" in proc.stdout
    assert f"reproduce: bt-run {task} --seed 5" in proc.stdout
    low = run_cli("eval", str(task), "--episodes", "1", "--min-success", "0.5", "--quiet", "--record", "none")
    assert low.returncode == 1 and "BELOW" in low.stdout
    ok = run_cli("eval", str(task), "--episodes", "1", "--min-success", "0", "--quiet", "--record", "none")
    assert ok.returncode == 0


def flaky_episode(job):
    """An episode function for the crash test: seed 1 raises, seed 2 kills its worker."""
    if job.seed == 1:
        raise ValueError("plugin blew up")
    if job.seed == 2:
        os._exit(7)
    return run_episode(job)


def test_exception_and_worker_crash_are_episode_failures(write_task):
    task = write_task(GRIP_NOTHING)
    rep = evaluate(task, 5, workers=2, episode=flaky_episode)
    rows = {r["seed"]: r for r in rep["per_episode"]}
    assert sorted(rows) == [0, 1, 2, 3, 4]
    assert rows[1]["reason"] == "EXCEPTION" and "ValueError: plugin blew up" in rows[1]["message"]
    assert rows[2]["reason"] == "EXCEPTION" and "exit code 7" in rows[2]["message"]
    for s in (0, 3, 4):  # the evaluation went on after the crash, on a fresh worker
        assert rows[s]["reason"] == "NO_CONTACT" and rows[s]["ticks"] > 0
    assert rep["failures_by_reason"] == {"NO_CONTACT": 3, "EXCEPTION": 2}


@pytest.mark.parametrize("argv, message", [
    (["--episodes", "0"], "--episodes: must be >= 1 (got 0)"),
    (["--episodes", "2", "--workers", "0"], "--workers: must be >= 1"),
    (["--episodes", "2", "--seed", "-1"], "--seed: must be >= 0"),
    (["--episodes", "2", "--min-success", "1.5"], "--min-success: must be a rate in [0, 1]"),
    (["--episodes", "2", "--address", "auto"], "--address: only applies to --backend ray"),
    (["--episodes", "2", "--scene", "nope.yaml"], "--scene: scene file not found: nope.yaml"),
])
def test_bad_flags_exit_2(argv, message, capsys):
    assert main(["eval", str(PICK), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_bad_task_exit_2(tmp_path, capsys):
    assert main(["eval", str(tmp_path / "missing.yaml"), "--episodes", "2"]) == 2
    assert "missing.yaml" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("task: x\ntree:\n  sequence:\n    - close_griper: {}\n")
    assert main(["eval", str(bad), "--episodes", "2"]) == 2
    assert "bad.yaml:4:7" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse: a wrong choice
        main(["eval", str(PICK), "--episodes", "2", "--record", "some"])
    assert exc.value.code == 2


def test_record_keeps_failures_only(write_task, tmp_path):
    fail_dir, ok_dir = tmp_path / "fail", tmp_path / "ok"
    rep = evaluate(write_task(GRIP_NOTHING), 2, workers=2, record="failures", record_dir=fail_dir)
    assert sorted(p.name for p in fail_dir.iterdir()) == ["seed0.rrd", "seed1.rrd"]
    assert all(r["log"] and os.path.getsize(r["log"]) > 1000 for r in rep["per_episode"])
    rep = evaluate(PICK, 1, seed=3, workers=1, record="failures", record_dir=ok_dir)
    assert rep["successes"] == 1 and rep["per_episode"][0]["log"] is None
    assert list(ok_dir.iterdir()) == []  # a directory the user named stays, even empty
    # The default directory (runs/<task>/eval-<time>/) is not left behind empty.
    runs = Path.cwd() / "runs" / "pick_cup"  # evaluate's default is relative to the working directory
    before = set(runs.glob("eval-*"))
    rep = evaluate(PICK, 1, seed=3, workers=1, record="failures")
    assert rep["successes"] == 1 and rep["record_dir"] is None
    assert set(runs.glob("eval-*")) == before


def test_ray_backend_without_ray_is_exit_2(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # as if ray were not installed
    assert main(["eval", str(PICK), "--episodes", "1", "--backend", "ray"]) == 2
    assert "pip install 'bt_manip[ray]'" in capsys.readouterr().err


def no_episode(job):
    """An episode function that must not be called."""
    raise AssertionError(f"episode {job.seed} ran")


def test_default_record_dir_checked_before_any_episode(tmp_path, monkeypatch, capsys):
    # The default recording directory runs/<task>/eval-<time>/ is checked as --record-dir is: here
    # ./runs is a file, so nothing can be recorded; exit 2 naming the directory, no episode, no report.
    import re

    from bt_manip.errors import TaskError

    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").write_text("not a directory\n")
    report = tmp_path / "r.json"
    assert main(["eval", str(PICK), "-n", "2", "-j", "1", "--quiet", "--report", str(report)]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(r"error: --record-dir: cannot write runs/pick_cup/eval-\d{8}-\d{6}: runs is not a "
                        r"directory \(the default directory of --record failures; choose one with "
                        r"--record-dir DIR, or --record none\)", err.splitlines()[-1]), err
    assert "Traceback" not in err and not report.exists()
    with pytest.raises(TaskError, match=r"--record-dir: cannot write runs/pick_cup/eval-.* --record all;"):
        evaluate(PICK, 2, workers=1, record="all", episode=no_episode)
    # the directory given with --record-dir keeps its own message (no note about the default)
    assert main(["eval", str(PICK), "-n", "2", "--quiet", "--record-dir", "runs/x"]) == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        "error: --record-dir: cannot write runs/x: runs is not a directory")
    # nothing to record, nothing checked: the evaluation runs
    rep = evaluate(PICK, 1, seed=3, workers=1, record="none")
    assert rep["successes"] == 1 and rep["record_dir"] is None
