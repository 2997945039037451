"""An evaluation worker process: :func:`main` with ``IN_FD OUT_FD`` (started by the local backend).

It reads pickled messages on ``IN_FD`` (first ``(sys.path, episode function)``, then one
:class:`~bt_manip.eval.episode.EpisodeJob` at a time, ``None`` to stop) and answers each job with its
row on ``OUT_FD``. A fresh interpreter rather than a fork: no pybullet client, thread or lock of the
parent is inherited, and the parent's ``__main__`` is never re-imported. Its own stdout goes to the
parent's stderr, so ``bt eval``'s stdout stays the summary.

:func:`run_job` is what a worker (and a ray task) does with one job. An episode is a pure function
of its task and seed, so with ``--record failures`` an episode runs first without a recording and
only one that fails runs again, recorded: the recording (and importing rerun) is paid for the few
failures, not for every episode, and the row is that of the recorded run. A worker keeps the
plant's world between its episodes (``Plant.reuse_worlds``: the floor, table and arm are not loaded
again), which gives every episode the report a new world gives it.
"""

from __future__ import annotations

import signal
import sys
from dataclasses import replace
from multiprocessing.connection import Connection


def run_job(job, episode) -> dict:
    """The row of ``job``: ``safe_episode(job, episode)``; with ``record="failures"``, first
    unrecorded and, only when that episode did not succeed, again with the recording."""
    from ..plant.plant import Plant
    from .episode import safe_episode

    Plant.reuse_worlds = True
    if job.record != "failures":
        return safe_episode(job, episode)
    row = safe_episode(replace(job, record="none"), episode)
    if row["success"]:
        return row
    return safe_episode(job, episode)


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    conn_in, conn_out = Connection(int(argv[0]), writable=False), Connection(int(argv[1]), readable=False)
    try:
        import pickle

        sys.path[:] = pickle.loads(conn_in.recv_bytes())
        episode = pickle.loads(conn_in.recv_bytes())
        while True:
            job = conn_in.recv()
            if job is None:
                return 0
            conn_out.send(run_job(job, episode))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
