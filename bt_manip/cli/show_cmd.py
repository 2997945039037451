"""``bt show TASK [--format ascii|dot|json]``: the tree as built, Safety wrappers included."""

from __future__ import annotations

import json

from ..builder import build_tree
from ..spec.loader import load_task
from ..views import ascii_tree, dot_tree, tree_dict


def add_parser(sub, name):
    p = sub.add_parser(name, help="draw a task's tree (subtrees expanded, Safety wrappers visible)")
    p.add_argument("task", metavar="TASK")
    p.add_argument("--format", choices=["ascii", "dot", "json"], default="ascii")
    return p


def main(args) -> int:
    spec = load_task(args.task)
    tree = build_tree(spec)
    d = tree_dict(tree.root)
    if args.format == "json":
        print(json.dumps(d, indent=2))
    elif args.format == "dot":
        print(dot_tree(d))
    else:
        print(ascii_tree(d))
    return 0
