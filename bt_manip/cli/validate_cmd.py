"""``bt validate TASK...``: load and check task files (and library files); nothing runs."""

from __future__ import annotations

import sys

from ..errors import TaskError
from ..spec.loader import is_library, load_library, load_task
from .common import print_error


def add_parser(sub, name):
    p = sub.add_parser(name, help="check task files (or library files for include:) without running them")
    p.add_argument("tasks", nargs="+", metavar="TASK", help="task YAML files")
    return p


def main(args) -> int:
    bad = 0
    for path in args.tasks:
        try:
            if is_library(path):
                lib = load_library(path)
                names = ", ".join(lib.subtrees.values()) or "none"
                print(f"ok: {path} (library: subtrees {names}; bodies are checked where a task uses them)")
                continue
            spec = load_task(path)
        except TaskError as exc:
            print_error(exc)
            bad += 1
            continue
        n = sum(1 for _ in spec.tree.walk())
        extra = []
        if spec.subtrees:
            extra.append(f"subtrees {', '.join(spec.subtrees)}")
        if spec.plugins:
            extra.append(f"{len(spec.plugins)} plugin{'s' if len(spec.plugins) > 1 else ''}")
        print(f"ok: {path} ({spec.task}: {n} nodes{'; ' + '; '.join(extra) if extra else ''})")
    if bad:
        print(f"{bad} of {len(args.tasks)} files are invalid", file=sys.stderr)
        return 2
    return 0
