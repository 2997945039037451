"""Helpers shared by the subcommands: loading with clear errors, printing diagnostics, and
checking output paths before anything runs."""

from __future__ import annotations

import errno
import sys
import tempfile
from pathlib import Path

from ..errors import TaskError


def print_error(exc: TaskError) -> None:
    for d in exc.diagnostics:
        print(f"error: {d}", file=sys.stderr)


def check_output(flag: str, path: str | Path, directory: bool = False) -> None:
    """Raise :class:`TaskError` (exit 2) unless ``path`` can be written: a file (or, with
    ``directory``, a directory to put files in), creating the missing parent directories.

    Nothing is left behind: an existing file is opened for appending and closed unchanged; a new
    one is tried as a temporary file in the deepest directory that exists.
    """
    p = Path(path)

    def fail(reason: str) -> TaskError:
        return TaskError.at(None, flag, f"cannot write {path}: {reason}")

    if str(path) == "":
        raise fail("the path is empty")
    if p.exists():
        if directory and not p.is_dir():
            raise fail("it exists and is not a directory")
        if not directory and p.is_dir():
            raise fail("it is a directory")
    anc = p if directory else p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise fail(f"{anc} is not a directory")
    try:
        if p.exists() and not directory:
            open(p, "ab").close()
        else:
            with tempfile.NamedTemporaryFile(dir=anc, prefix=".bt-write-check-"):
                pass
    except OSError as exc:
        if exc.errno == errno.ENOENT:  # e.g. /proc: the directory exists but takes no new files
            raise fail(f"cannot create files in {anc}") from None
        where = "" if p.exists() or anc == (p if directory else p.parent) else f" (in {anc})"
        raise fail(f"{exc.strerror or exc}{where}") from None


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
