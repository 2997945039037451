"""Helpers shared by the subcommands: loading with clear errors and printing diagnostics (output
paths are checked by :func:`bt_manip.log.outputs.check_output`)."""

from __future__ import annotations

import sys

from ..errors import TaskError


def print_error(exc: TaskError) -> None:
    for d in exc.diagnostics:
        print(f"error: {d}", file=sys.stderr)


def seconds(text: str) -> float:
    """An argparse type: a finite number of seconds >= 0 (0 means no limit)."""
    import argparse
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds (got {text!r})") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= 0, 0 for no limit (got {text!r})")
    return v


class stdout_to_stderr:
    """``with stdout_to_stderr(on) as real_stdout:`` while ``on``, everything printed to stdout (by
    Python or by native code such as pybullet) goes to stderr, and ``real_stdout`` is a text file
    on the original stdout (for ``--report -``). When not ``on``, ``real_stdout`` is ``sys.stdout``."""

    def __init__(self, on: bool):
        self.on = on
        self.saved: int | None = None

    def __enter__(self):
        if not self.on:
            return sys.stdout
        import os

        sys.stdout.flush()
        self.saved = os.dup(1)
        os.dup2(2, 1)
        self.real = open(self.saved, "w", encoding="utf-8", closefd=False)
        self.old_stdout = sys.stdout
        sys.stdout = sys.stderr
        return self.real

    def __exit__(self, *exc) -> None:
        if self.saved is None:
            return
        import os

        sys.stdout = self.old_stdout
        try:
            self.real.flush()
        except OSError:
            pass
        sys.stderr.flush()
        os.dup2(self.saved, 1)
        os.close(self.saved)
        self.saved = None
