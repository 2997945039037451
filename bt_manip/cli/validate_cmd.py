"""``bt validate TASK...``: load and check task files; nothing runs."""

from __future__ import annotations

import sys

from ..errors import TaskError
from ..spec.loader import load_task
from .common import print_error


def add_parser(sub, name):
    p = sub.add_parser(name, help="check task files without running them")
    p.add_argument("tasks", nargs="+", metavar="TASK", help="task YAML files")
    return p


def main(args) -> int:
    bad = 0
    for path in args.tasks:
        try:
            spec = load_task(path)
        except TaskError as exc:
            print_error(exc)
            bad += 1
            continue
        n = sum(1 for _ in spec.tree.walk())
        print(f"ok: {path} ({spec.task}: {n} nodes)")
    if bad:
        print(f"{bad} of {len(args.tasks)} task files are invalid", file=sys.stderr)
        return 2
    return 0
