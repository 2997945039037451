"""``bt schema [-o FILE] [--task T]``: the JSON schema of task files, generated from the registry."""

from __future__ import annotations

import json
from pathlib import Path

from ..plugins import base_registry
from ..schema import task_schema
from .common import check_output


def add_parser(sub, name):
    p = sub.add_parser(name, help="write the JSON schema of task files (for editors)")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    p.add_argument("--task", metavar="TASK", help="include the plugins and subtrees of this task (its plugins "
                                                  "are read without running them unless --trust-plugins)")
    from .validate_cmd import add_trust_flags

    add_trust_flags(p)
    return p


def registry_and_subtrees(task: str | None, *, trust_plugins: bool = True):
    """The registry (with the task's plugins) and the task's subtree parameters, by name."""
    if task is None:
        return base_registry(), None
    from ..spec.loader import load_task_library

    return load_task_library(task, trust_plugins=trust_plugins)


def schema_text(task: str | None = None, *, trust_plugins: bool = False) -> str:
    registry, subtrees = registry_and_subtrees(task, trust_plugins=trust_plugins)
    return json.dumps(task_schema(registry, subtrees), indent=2, default=str) + "\n"


def main(args) -> int:
    from .validate_cmd import apply_trust_flags

    apply_trust_flags(args)
    if args.output:
        check_output("-o", args.output)
    text = schema_text(args.task, trust_plugins=args.trust_plugins)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0
