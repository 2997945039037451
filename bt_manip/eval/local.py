"""The local backend: episodes in a pool of worker processes on this machine.

Each worker is its own Python process (:mod:`bt_manip.eval.worker`) with its own pybullet
clients, and runs one episode at a time. The parent hands out episodes one by one over a pipe per
worker, so it always knows which episode each worker holds: when a worker dies (a segfault in a
native library, ``os._exit`` in a plugin, the OOM killer), that episode becomes a failure with
reason ``EXCEPTION``, a fresh worker takes its place, and the evaluation goes on. A worker whose
episode runs :data:`KILL_MARGIN_S` past the episode's wall-time limit (the worker's own limit
could not stop it: native code that never returns) is killed the same way, its episode a failure
with reason ``WALL_TIME_LIMIT``.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable
from multiprocessing.connection import Connection, wait

from .episode import EpisodeJob, exception_row, run_episode

#: How long past an episode's wall-time limit the parent waits for its row before killing the worker (s).
KILL_MARGIN_S = 30.0


#: The worker's start: pybullet prints its build time to stderr from C when imported (and importing
#: bt_manip imports it); that line would cut through the progress bar, so it goes to /dev/null.
_BOOT = """
import ctypes, os, sys
saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
os.dup2(devnull, 2)
try:
    import pybullet
finally:
    ctypes.CDLL(None).fflush(None)
    os.dup2(saved, 2)
    os.close(saved)
    os.close(devnull)
from bt_manip.eval.worker import main
sys.exit(main(sys.argv[1:]))
"""


def _death(exitcode: int | None) -> str:
    if exitcode is None:
        return "worker process died while running this episode"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"worker process died while running this episode (killed by {name})"
    return f"worker process died while running this episode (exit code {exitcode})"


class _Worker:
    """One worker process and its two pipes."""

    def __init__(self, episode_blob: bytes):
        to_r, to_w = os.pipe()
        from_r, from_w = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", _BOOT, str(to_r), str(from_w)],
                pass_fds=(to_r, from_w), stdin=subprocess.DEVNULL, stdout=2,
            )
        finally:
            os.close(to_r)
            os.close(from_w)
        self.out = Connection(to_w, readable=False)
        self.inp = Connection(from_r, writable=False)
        self.out.send_bytes(pickle.dumps(list(sys.path)))
        self.out.send_bytes(episode_blob)
        self.job: EpisodeJob | None = None
        self.t0 = 0.0

    def give(self, job: EpisodeJob) -> None:
        self.job = job
        self.t0 = time.perf_counter()
        self.out.send(job)

    def stop(self) -> None:
        try:
            self.out.send(None)
        except OSError:
            pass

    def close(self, kill: bool = False) -> None:
        if kill and self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.out.close()
        self.inp.close()


def _overdue(w: "_Worker") -> bool:
    limit = w.job.wall_limit_s if w.job is not None else None
    return bool(limit) and time.perf_counter() - w.t0 > limit + KILL_MARGIN_S


def run_local(
    jobs: Iterable[EpisodeJob],
    workers: int,
    on_row: Callable[[dict], None],
    episode: Callable[[EpisodeJob], dict] = run_episode,
) -> list[dict]:
    """Run ``jobs`` on ``workers`` processes; call ``on_row`` as each finishes; return all rows.

    ``episode`` is the function a worker calls per job (importable by name, so that it can be
    sent to the workers); any exception it raises, or the death of its worker, is that episode's
    EXCEPTION row.
    """
    pending = deque(jobs)
    rows: list[dict] = []
    if not pending:
        return rows
    blob = pickle.dumps(episode)
    pool: list[_Worker] = []
    try:
        for _ in range(max(1, min(workers, len(pending)))):
            w = _Worker(blob)
            w.give(pending.popleft())
            pool.append(w)
        while pool:
            by_conn = {w.inp: w for w in pool}
            ready = wait(list(by_conn), timeout=1.0)
            overdue = [w for w in pool if w.inp not in ready and _overdue(w)]
            for conn in ready + [w.inp for w in overdue]:
                w = by_conn[conn]
                try:
                    if w in overdue:
                        w.proc.kill()
                        w.proc.wait()
                        limit = w.job.wall_limit_s
                        row = exception_row(w.job, f"the episode did not end within wall_limit_s = {limit:g} s "
                                                   f"(+{KILL_MARGIN_S:g} s); its worker process was killed",
                                            time.perf_counter() - w.t0, status="TIMEOUT", reason="WALL_TIME_LIMIT")
                        raise EOFError
                    row = conn.recv()
                except (EOFError, OSError):  # the worker died holding its job (or was killed, above)
                    code = w.proc.wait()
                    if w not in overdue:
                        row = exception_row(w.job, _death(code), time.perf_counter() - w.t0)
                    w.close()
                    pool.remove(w)
                    w = _Worker(blob) if pending else None
                    if w is not None:
                        pool.append(w)
                rows.append(row)
                on_row(row)
                if w is None:
                    continue
                if pending:
                    w.give(pending.popleft())
                else:
                    w.stop()
                    w.close()
                    pool.remove(w)
    finally:
        for w in pool:
            w.close(kill=True)
    return rows
