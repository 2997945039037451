"""``bt skills [--json] [--task T]``: every node kind with its fields, units, defaults, keys and docs."""

from __future__ import annotations

import json

from ..catalog import catalog, format_catalog
from .schema_cmd import registry_and_subtrees


def add_parser(sub, name):
    p = sub.add_parser(name, help="list node kinds and success criteria with their fields")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--task", metavar="TASK", help="include the plugins and subtrees of this task")
    p.add_argument("kinds", nargs="*", metavar="KIND", help="show only these kinds")
    return p


def main(args) -> int:
    registry, subtrees = registry_and_subtrees(args.task)
    cat = catalog(registry, subtrees)
    if args.kinds:
        from ..errors import TaskError, did_you_mean

        known = ({n["kind"] for n in cat["nodes"]} | {s["name"] for s in cat["subtrees"]}
                 | {c["kind"] for c in cat["criteria"]})
        for k in args.kinds:
            if k not in known:
                raise TaskError.at(None, "KIND", f"unknown node kind or success criterion '{k}'"
                                   f"{did_you_mean(k, known)}")
        cat = {"nodes": [n for n in cat["nodes"] if n["kind"] in args.kinds],
               "subtrees": [s for s in cat["subtrees"] if s["name"] in args.kinds],
               "criteria": [c for c in cat["criteria"] if c["kind"] in args.kinds]}
    print(json.dumps(cat, indent=2, default=str) if args.json else format_catalog(cat))
    return 0
