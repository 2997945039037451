"""One episode of an evaluation, run inside a worker process (or a ray task).

A worker loads the task itself (a loaded task holds the registry and, later, pybullet handles, none
of which cross a process boundary), runs :func:`bt_manip.run_task` with the episode's seed and turns
the run report into one compact row. Nothing that goes wrong inside an episode escapes it: an
exception anywhere (loading, building the plant, a skill) becomes that episode's failure with the
reason ``EXCEPTION``.
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from ..runner import DEFAULT_TICK_LIMIT_S, DEFAULT_WALL_LIMIT_S

RECORD_MODES = ("none", "failures", "all")

#: Loaded tasks of this process, by (path, modification time): a worker loads each task once.
_TASKS: dict[tuple[str, float], object] = {}


@dataclass(frozen=True)
class EpisodeJob:
    """Everything a worker needs to run one episode; plain data, so it pickles."""

    task_path: str
    seed: int
    scene: str | None = None
    record: str = "none"  # one of RECORD_MODES
    record_dir: str | None = None
    #: Wall-clock limits of the episode (``run_task``'s ``tick_limit_s`` and ``wall_limit_s``).
    tick_limit_s: float | None = DEFAULT_TICK_LIMIT_S
    wall_limit_s: float | None = DEFAULT_WALL_LIMIT_S

    def record_path(self) -> Path | None:
        if self.record == "none" or self.record_dir is None:
            return None
        return Path(self.record_dir) / f"seed{self.seed}.rrd"


def load_cached(task_path: str):
    from ..spec.loader import load_task

    key = (task_path, os.stat(task_path).st_mtime)
    spec = _TASKS.get(key)
    if spec is None:
        spec = load_task(task_path)
        _TASKS[key] = spec
    return spec


def _recorder(job: EpisodeJob):
    """The observer that records one episode (keeping the file per ``job.record``), or None."""
    path = job.record_path()
    if path is None:
        return None
    from ..log.recorder import RerunRecorder

    return RerunRecorder.for_mode(job.record, path)


def row_from_report(report: dict, wall_time_s: float) -> dict:
    """The per-episode row of an evaluation report, from one run report."""
    failure = report.get("failure") or {}
    safety = report.get("safety") or {}
    return {
        "seed": report["seed"],
        "success": bool(report["success"]),
        "exit_code": int(report["exit_code"]),
        "status": report["status"],
        "reason": failure.get("reason"),
        "node": failure.get("node"),
        "message": failure.get("message"),
        "ticks": report.get("ticks"),
        "ended_in_tick": report.get("ended_in_tick"),
        "sim_time_s": report.get("sim_time_s"),
        "wall_time_s": round(wall_time_s, 4),
        "peak_force_n": safety.get("peak_force_n"),
        "max_tcp_speed_mps": safety.get("max_tcp_speed_mps"),
        "min_human_distance_m": safety.get("min_human_distance_m"),
        "estop": bool(safety.get("estop", False)),
        "objects": {name: {"position_m": o["position_m"], "orientation_xyzw": o["orientation_xyzw"]}
                    for name, o in (report.get("objects") or {}).items()},
        "log": report.get("log"),
    }


def exception_row(job: EpisodeJob, message: str, wall_time_s: float = 0.0, *, status: str = "ERROR",
                  reason: str = "EXCEPTION") -> dict:
    """The row of an episode that raised or whose worker died: a failure with reason EXCEPTION
    (or the ``status`` and ``reason`` given, e.g. TIMEOUT / WALL_TIME_LIMIT for a worker killed
    because its episode ran far over its wall-time limit)."""
    return {
        "seed": job.seed, "success": False, "exit_code": 1, "status": status, "reason": reason,
        "node": None, "message": message, "ticks": None, "ended_in_tick": None, "sim_time_s": None,
        "wall_time_s": round(wall_time_s, 4), "peak_force_n": None, "max_tcp_speed_mps": None,
        "min_human_distance_m": None, "estop": False, "objects": {}, "log": None,
    }


def run_episode(job: EpisodeJob) -> dict:
    """Run one episode and return its row. Raises whatever the episode raises (see safe_episode)."""
    from ..runner import run_task

    spec = load_cached(job.task_path)
    recorder = _recorder(job)  # deletes its file at the end unless the mode keeps it
    t0 = time.perf_counter()  # the episode: plant, tree and run; not loading the task file
    report = run_task(spec, seed=job.seed, scene=job.scene, observers=[recorder] if recorder else [],
                      tick_limit_s=job.tick_limit_s, wall_limit_s=job.wall_limit_s)
    return row_from_report(report, time.perf_counter() - t0)


def safe_episode(job: EpisodeJob, episode=run_episode) -> dict:
    """``episode(job)``, with any exception turned into an EXCEPTION row (the message has the cause)."""
    t0 = time.perf_counter()
    try:
        return episode(job)
    except BaseException as exc:  # noqa: BLE001 - one episode must not end the evaluation
        if isinstance(exc, KeyboardInterrupt):
            raise
        last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
        where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
        return exception_row(job, f"{type(exc).__name__}: {exc}{where}", time.perf_counter() - t0)
