"""Ctrl-C (SIGINT), SIGTERM and the run guard's SIGALRM held back while a recorder writes, so
files are never cut mid-record.

Python raises ``KeyboardInterrupt`` between any two bytecodes (and the run guard's SIGALRM handler
raises inside whatever code runs, :class:`bt_manip.runner.RunGuard`). Inside a recorder that could
mean half of a batch sent (and sent again at the end), or an MCAP record half written. Within
:func:`deferred_signals` the three signals are only noted; they take effect, with the handlers that
were installed before, as soon as the block is left. Outside the main thread (where Python runs no
signal handlers) it does nothing.
"""

from __future__ import annotations

import signal
import threading

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)


class deferred_signals:
    """``with deferred_signals(): ...`` (a class, not a generator: it is entered every tick)."""

    __slots__ = ("old", "pending")

    def __enter__(self):
        self.old = None
        if threading.current_thread() is not threading.main_thread():
            return self
        self.pending = []
        old = {}
        try:
            for s in _SIGNALS:
                old[s] = signal.signal(s, self._hold)
        finally:
            self.old = old
        return self

    def _hold(self, signum, frame):
        self.pending.append((signum, frame))

    def __exit__(self, *exc) -> None:
        old = self.old
        if old is None:
            return
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        for signum, frame in self.pending:
            h = old.get(signum)
            if callable(h):
                h(signum, frame)  # SIGINT's default handler raises KeyboardInterrupt here
            elif h != signal.SIG_IGN:
                signal.raise_signal(signum)
