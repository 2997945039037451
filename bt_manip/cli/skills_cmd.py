"""``bt skills [--json]``: every node kind with its fields, units, defaults, keys and docs."""

from __future__ import annotations

import json

from ..catalog import catalog, format_catalog
from ..registry import default_registry


def add_parser(sub, name):
    p = sub.add_parser(name, help="list node kinds and success criteria with their fields")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    return p


def main(args) -> int:
    cat = catalog(default_registry())
    print(json.dumps(cat, indent=2, default=str) if args.json else format_catalog(cat))
    return 0
