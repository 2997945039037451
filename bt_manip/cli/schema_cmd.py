"""``bt schema [-o FILE]``: the JSON schema of task files, generated from the registry."""

from __future__ import annotations

import json
from pathlib import Path

from ..registry import default_registry
from ..schema import task_schema


def add_parser(sub, name):
    p = sub.add_parser(name, help="write the JSON schema of task files (for editors)")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    return p


def main(args) -> int:
    text = json.dumps(task_schema(default_registry()), indent=2, default=str) + "\n"
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0
