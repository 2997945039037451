"""Errors that reach the user: every one carries a position and a tree path.

A :class:`TaskError` holds one or more :class:`Diagnostic` lines, each of the form::

    tasks/x.yaml:12:7: tree.sequence[2].close_gripper.max_force_n: must be > 0 (got -5)

The command line prints them and exits with code 2; nothing else runs.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class SourcePos:
    """Where something is in a source file (1-based line and column)."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Diagnostic:
    pos: SourcePos | None
    path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.pos}: " if self.pos else ""
        path = f"{self.path}: " if self.path else ""
        return f"{where}{path}{self.message}"


class TaskError(Exception):
    """Invalid input: a task, scene, plugin or flag. Exit code 2."""

    exit_code = 2

    def __init__(self, diagnostics: Diagnostic | Sequence[Diagnostic]):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics = list(diagnostics)
        super().__init__("\n".join(str(d) for d in self.diagnostics))

    @classmethod
    def at(cls, pos: SourcePos | None, path: str, message: str) -> "TaskError":
        return cls(Diagnostic(pos, path, message))


def close_match(word: str, candidates: Iterable[str]) -> str | None:
    """The candidate closest to ``word``, or None when nothing is close."""
    matches = difflib.get_close_matches(str(word), sorted(set(candidates)), n=1, cutoff=0.6)
    return matches[0] if matches else None


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """A ' (did you mean 'x'?)' suffix, or '' when nothing is close."""
    match = close_match(word, candidates)
    return f" (did you mean '{match}'?)" if match else ""


def did_you_mean_file(written: str, tried: Path, pattern: str = "*.yaml") -> str:
    """A did-you-mean suffix for a file that does not exist: the closest name among the files of
    its directory that match ``pattern``, shown as ``written`` with its last part replaced."""
    try:
        names = {p.stem: p.name for p in tried.parent.glob(pattern) if p.is_file()}
    except OSError:
        return ""
    stem = close_match(tried.stem, names)  # by stem: a shared '.yaml' makes any two names close
    if stem is None:
        return ""
    match = names[stem]
    head, sep, _ = str(written).rpartition("/")
    return f" (did you mean '{head}{sep}{match}'?)"


def format_path(parts: Sequence[str | int]) -> str:
    """('tree', 'sequence', 2, 'lift') -> 'tree.sequence[2].lift'."""
    out = ""
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out
