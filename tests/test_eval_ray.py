"""``bt eval --backend ray`` on a local ray instance gives the local backend's results."""

from __future__ import annotations

import pytest

from bt_manip.eval import evaluate

from .conftest import TASKS

ray = pytest.importorskip("ray")


def _det(report: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in report["per_episode"]]


def test_ray_backend_matches_local():
    local = evaluate(TASKS / "pick_cup.yaml", 3, seed=20, workers=2)
    remote = evaluate(TASKS / "pick_cup.yaml", 3, seed=20, workers=2, backend="ray")
    assert remote["backend"] == "ray" and not ray.is_initialized()  # started and shut down here
    assert [r["seed"] for r in remote["per_episode"]] == [20, 21, 22]
    assert _det(remote) == _det(local)
    assert remote["successes"] == local["successes"] and remote["wilson95"] == local["wilson95"]
    assert all(r["ticks"] > 30 for r in remote["per_episode"])
