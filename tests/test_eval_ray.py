"""``bt eval --backend ray`` on a local ray instance gives the local backend's results."""

from __future__ import annotations

import os

import pytest

from bt_manip.eval import evaluate
from bt_manip.eval.episode import run_episode

from .conftest import TASKS

ray = pytest.importorskip("ray")


def crash_on_21(job):
    """Seed 21's worker dies mid-episode; the others are ordinary episodes."""
    if job.seed == 21:
        os._exit(9)
    return run_episode(job)


def _det(report: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("wall_time_s", "message")} for r in report["per_episode"]]


def test_ray_backend_matches_local():
    local = evaluate(TASKS / "pick_cup.yaml", 3, seed=20, workers=2, episode=crash_on_21)
    remote = evaluate(TASKS / "pick_cup.yaml", 3, seed=20, workers=2, backend="ray", episode=crash_on_21)
    assert remote["backend"] == "ray" and not ray.is_initialized()  # started and shut down here
    assert [r["seed"] for r in remote["per_episode"]] == [20, 21, 22]
    assert _det(remote) == _det(local)
    assert remote["successes"] == local["successes"] and remote["wilson95"] == local["wilson95"]
    crashed = remote["per_episode"][1]
    assert crashed["reason"] == "EXCEPTION" and "ray task failed" in crashed["message"]
    assert remote["failures_by_reason"] == {"EXCEPTION": 1}
    for r in (remote["per_episode"][0], remote["per_episode"][2]):
        assert r["success"] and r["ticks"] > 30
