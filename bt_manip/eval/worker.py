"""An evaluation worker process: :func:`main` with ``IN_FD OUT_FD`` (started by the local backend).

It reads pickled messages on ``IN_FD`` (first ``(sys.path, episode function)``, then one
:class:`~bt_manip.eval.episode.EpisodeJob` at a time, ``None`` to stop) and answers each job with its
row on ``OUT_FD``. A fresh interpreter rather than a fork: no pybullet client, thread or lock of the
parent is inherited, and the parent's ``__main__`` is never re-imported. Its own stdout goes to the
parent's stderr, so ``bt eval``'s stdout stays the summary.
"""

from __future__ import annotations

import signal
import sys
from multiprocessing.connection import Connection


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    conn_in, conn_out = Connection(int(argv[0]), writable=False), Connection(int(argv[1]), readable=False)
    try:
        import pickle

        sys.path[:] = pickle.loads(conn_in.recv_bytes())
        episode = pickle.loads(conn_in.recv_bytes())
        from .episode import safe_episode

        while True:
            job = conn_in.recv()
            if job is None:
                return 0
            conn_out.send(safe_episode(job, episode))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
