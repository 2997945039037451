"""``bt schema [-o FILE] [--task T]``: the JSON schema of task files, generated from the registry."""

from __future__ import annotations

import json

from ..plugins import base_registry
from ..schema import task_schema
from .common import check_output


def add_parser(sub, name):
    p = sub.add_parser(name, help="write the JSON schema of task files (for editors)")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    p.add_argument("--task", metavar="TASK", help="include the plugins and subtrees of this task")
    return p


def registry_and_subtrees(task: str | None):
    """The registry (with the task's plugins) and the task's subtree parameters, by name."""
    if task is None:
        return base_registry(), None
    from ..spec.loader import load_task_library

    return load_task_library(task)


def schema_text(task: str | None = None) -> str:
    registry, subtrees = registry_and_subtrees(task)
    return json.dumps(task_schema(registry, subtrees), indent=2, default=str) + "\n"


def main(args) -> int:
    if args.output:
        check_output("-o", args.output)
    text = schema_text(args.task)
    if args.output:
        from ..runner import OutputError, write_atomic

        try:
            write_atomic(args.output, text.encode("utf-8"))  # an editor never reads half a schema
        except OSError as exc:
            raise OutputError(f"-o: cannot write {args.output}: {exc.strerror or exc} (the file is unchanged)") from None
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0
