"""Ctrl-C (SIGINT) and SIGTERM held back while a recorder writes, so files are never cut mid-record.

Python raises ``KeyboardInterrupt`` between any two bytecodes. Inside a recorder that could mean
half of a batch sent (and sent again at the end), or an MCAP record half written. Within
:func:`deferred_signals` the two signals are only noted; they take effect, with the handlers that
were installed before, as soon as the block is left. Outside the main thread (where Python runs no
signal handlers) it does nothing.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def deferred_signals():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[tuple[int, object]] = []

    def hold(signum, frame):
        pending.append((signum, frame))

    old = {}
    try:
        for s in _SIGNALS:
            old[s] = signal.signal(s, hold)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        for signum, frame in pending:
            h = old.get(signum)
            if callable(h):
                h(signum, frame)  # SIGINT's default handler raises KeyboardInterrupt here
            elif h != signal.SIG_IGN:
                signal.raise_signal(signum)
