"""Monte-Carlo evaluation: many seeded episodes of one task, in parallel, and their statistics.

Episode ``i`` runs with seed ``seed + i``; each one is an ordinary :func:`bt_manip.run_task`, so
``bt-run TASK --seed N`` reproduces any episode exactly. The result does not depend on the number of
workers or the backend: rows are sorted by seed, and only wall times differ between runs.

Python::

    from bt_manip.eval import evaluate
    report = evaluate("tasks/pick_cup.yaml", episodes=50, workers=2)
    report["success_rate"], report["wilson95"], report["failures_by_reason"]
"""

from __future__ import annotations

import datetime as _dt
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from ..errors import TaskError
from ..runner import DEFAULT_TICK_LIMIT_S, DEFAULT_WALL_LIMIT_S
from .episode import RECORD_MODES, EpisodeJob, run_episode
from .stats import failure_seeds, failures_by_reason, wilson

BACKENDS = ("local", "ray")

__all__ = ["evaluate", "wilson", "failures_by_reason", "EpisodeJob", "BACKENDS", "RECORD_MODES",
           "default_workers", "summarise"]


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    enabled = enabled and sys.stderr.isatty()  # a bar in a log file is thousands of carriage returns
    return tqdm(total=total, desc=desc, unit="ep", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, mininterval=0.5, smoothing=0.1)


def summarise(rows: list[dict], **header) -> dict:
    """The evaluation report (its fields: README, "Evaluation at scale") from per-episode rows;
    ``header`` fields go first."""
    rows = sorted(rows, key=lambda r: r["seed"])
    n = len(rows)
    ok = sum(1 for r in rows if r["success"])
    lo, hi = wilson(ok, n)
    peaks = [r["peak_force_n"] for r in rows if r["peak_force_n"] is not None]
    sims = [r["sim_time_s"] for r in rows if r["sim_time_s"] is not None]
    return {
        **header,
        "episodes": n,
        "successes": ok,
        "success_rate": round(ok / n, 6) if n else 0.0,
        "wilson95": [round(lo, 6), round(hi, 6)],
        "failures_by_reason": failures_by_reason(rows),
        "failure_seeds": failure_seeds(rows),
        "exit_codes": {str(k): sum(1 for r in rows if r["exit_code"] == k)
                       for k in sorted({r["exit_code"] for r in rows})},
        "estops": sum(1 for r in rows if r["estop"]),
        "peak_force_n": max(peaks) if peaks else None,
        "sim_time_s": round(sum(sims), 4),
        "per_episode": rows,
    }


def check_args(episodes: int, workers: int | None, seed: int, backend: str, record: str,
               min_success: float | None, address: str | None) -> None:
    """Flag checks, as TaskError (exit 2) naming the flag."""
    if episodes < 1:
        raise TaskError.at(None, "--episodes", f"must be >= 1 (got {episodes})")
    if workers is not None and workers < 1:
        raise TaskError.at(None, "--workers", f"must be >= 1 (got {workers})")
    if seed < 0:
        raise TaskError.at(None, "--seed", f"must be >= 0 (got {seed})")
    if backend not in BACKENDS:
        raise TaskError.at(None, "--backend", f"must be one of {', '.join(BACKENDS)} (got {backend!r})")
    if record not in RECORD_MODES:
        raise TaskError.at(None, "--record", f"must be one of {', '.join(RECORD_MODES)} (got {record!r})")
    if min_success is not None and not 0.0 <= min_success <= 1.0:
        raise TaskError.at(None, "--min-success", f"must be a rate in [0, 1] (got {min_success})")
    if address is not None and backend != "ray":
        raise TaskError.at(None, "--address", "only applies to --backend ray")


def check_record_dir(path: Path, record: str, *, default: bool) -> None:
    """TaskError (exit 2, flag ``--record-dir``) unless recordings can be written in ``path``; for
    the default directory the message says so and how to choose another."""
    from ..log.outputs import check_output

    try:
        check_output("--record-dir", path, directory=True)
    except TaskError as exc:
        if not default:
            raise
        d = exc.diagnostics[0]
        raise TaskError.at(d.pos, d.path, f"{d.message} (the default directory of --record {record}; "
                                          "choose one with --record-dir DIR, or --record none)") from None


def evaluate(
    task: str | Path,
    episodes: int,
    *,
    seed: int = 0,
    workers: int | None = None,
    scene: str | Path | None = None,
    backend: str = "local",
    address: str | None = None,
    record: str = "none",
    record_dir: str | Path | None = None,
    min_success: float | None = None,
    progress: bool = False,
    episode: Callable[[EpisodeJob], dict] = run_episode,
    tick_limit_s: float | None = DEFAULT_TICK_LIMIT_S,
    wall_limit_s: float | None = DEFAULT_WALL_LIMIT_S,
) -> dict:
    """Run ``episodes`` episodes of ``task`` with seeds ``seed .. seed+episodes-1``; return the report.

    The task (and ``scene``) are loaded here first, so bad input raises :class:`TaskError` before
    any worker starts. ``record``: ``none``, ``failures`` (keep the rerun recordings of failed
    episodes) or ``all``, in ``record_dir`` (default ``runs/<task>/eval-<time>/``), one
    ``seed<N>.rrd`` per episode; a directory that cannot be written raises :class:`TaskError` before
    any episode runs. ``episode`` is the per-job function (for tests). ``tick_limit_s`` and
    ``wall_limit_s`` are each episode's wall-clock limits (see :func:`bt_manip.run_task`).

    SIGINT (``KeyboardInterrupt``) or SIGTERM (``KeyboardInterrupt("SIGTERM")``) while the episodes
    run stops the workers at once and returns the report of the episodes that finished, with
    ``interrupted`` set to the signal's name (None for an evaluation that ran to its end) and
    ``episodes_requested`` the number asked for.
    """
    from ..runner import resolve_scene
    from ..spec.loader import load_task

    check_args(episodes, workers, seed, backend, record, min_success, address)
    task_path = Path(task)
    spec = load_task(task_path, scene=scene)  # TaskError on bad input (also against scene): nothing has started yet
    loaded_scene = resolve_scene(spec, scene)
    if backend == "ray":
        from .ray_backend import check_reachable, import_ray

        import_ray()
        if address is not None:
            check_reachable(address)  # before the progress bar, and not minutes of ray's retries
    n_workers = workers if workers is not None else (None if backend == "ray" else default_workers())
    if n_workers is not None:
        n_workers = min(n_workers, episodes)
    rec_dir = None
    if record != "none":
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        rec_dir = Path(record_dir) if record_dir else Path("runs") / spec.task / f"eval-{stamp}"
        check_record_dir(rec_dir, record, default=not record_dir)
        rec_dir.mkdir(parents=True, exist_ok=True)
        rec_dir = rec_dir.resolve()
    jobs = [EpisodeJob(str(task_path.resolve()), seed + i, str(Path(scene).resolve()) if scene else None,
                       record, str(rec_dir) if rec_dir else None, tick_limit_s=tick_limit_s or None,
                       wall_limit_s=wall_limit_s or None) for i in range(episodes)]
    bar = _progress(episodes, progress, spec.task)
    done = [0, 0]
    finished: list[dict] = []
    interrupted = None

    def on_row(row: dict) -> None:
        finished.append(row)
        done[0] += 1
        done[1] += int(row["success"])
        bar.set_postfix_str(f"success {done[1]}/{done[0]} = {100.0 * done[1] / done[0]:.1f}%", refresh=False)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        if backend == "ray":
            from .ray_backend import run_ray

            rows = run_ray(jobs, n_workers, on_row, address=address, episode=episode)
        else:
            from .local import run_local

            rows = run_local(jobs, n_workers, on_row, episode=episode)
    except KeyboardInterrupt as exc:  # the workers are stopped by now; keep every finished episode
        interrupted = str(exc.args[0]) if exc.args and exc.args[0] in ("SIGINT", "SIGTERM") else "SIGINT"
        rows = list(finished)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    if rec_dir is not None and not record_dir and rec_dir.is_dir() and not any(rec_dir.iterdir()):
        rec_dir.rmdir()  # the default directory, and nothing was kept in it (no episode failed)
        rec_dir = None
    report = summarise(
        rows,
        task=spec.task,
        file=str(task_path),
        scene=str(loaded_scene.path) if loaded_scene is not None else None,
        seed=seed,
        seeds=[seed, seed + episodes - 1],
        backend=backend,
        workers=n_workers,
        record=record,
        record_dir=str(rec_dir) if rec_dir else None,
    )
    report["episodes_requested"] = episodes
    report["interrupted"] = interrupted
    report["tick_limit_s"] = tick_limit_s or None
    report["wall_limit_s"] = wall_limit_s or None
    report["wall_time_s"] = round(wall, 4)
    report["episodes_per_s"] = round(len(rows) / wall, 4) if wall > 0 else None
    report["min_success"] = min_success
    report["passed"] = interrupted is None and (min_success is None or report["success_rate"] >= min_success)
    report["per_episode"] = report.pop("per_episode")  # the long list last
    return report
