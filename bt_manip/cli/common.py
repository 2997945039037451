"""Helpers shared by the subcommands: loading with clear errors, printing diagnostics."""

from __future__ import annotations

import sys

from ..errors import TaskError


def print_error(exc: TaskError) -> None:
    for d in exc.diagnostics:
        print(f"error: {d}", file=sys.stderr)
