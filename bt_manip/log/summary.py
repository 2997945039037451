"""One-line summaries of a run report, shared by ``bt-run``'s last line and the recording."""

from __future__ import annotations


def ticks_text(report: dict) -> str:
    """``172 ticks``; for a run that ended inside a tick, the tick it ended in (``failed in tick 1``:
    the first tick raised), and for one that raised between ticks, how many had completed."""
    n, during = report["ticks"], report.get("ended_in_tick")
    what = {"ERROR": "failed", "INTERRUPTED": "interrupted", "TIMEOUT": "timed out"}.get(report["status"])
    if what and during is not None:
        return f"{what} in tick {during}"
    if what and report.get("phase") == "setup":
        return f"{what} in setup, before the first tick"
    if what:
        return f"{what} after {n} tick{'' if n == 1 else 's'}"
    return f"{n} tick{'' if n == 1 else 's'}"
