"""``bt show TASK [--format ascii|dot|json] [--png OUT]``: the tree as built, subtrees expanded and
Safety wrappers included."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from ..builder import build_tree
from ..errors import TaskError
from ..spec.loader import load_task
from ..views import ascii_tree, dot_tree, tree_dict
from .common import check_output


def add_parser(sub, name):
    p = sub.add_parser(name, help="draw a task's tree (subtrees expanded, Safety wrappers visible)")
    p.add_argument("task", metavar="TASK")
    p.add_argument("--format", choices=["ascii", "dot", "json"], default="ascii")
    p.add_argument("--png", metavar="OUT", help="also render the tree to a PNG file with graphviz 'dot'")
    return p


def render_png(dot_source: str, out: Path) -> None:
    """Render dot source with the graphviz ``dot`` program; a clear error when it is missing."""
    exe = shutil.which("dot")
    if exe is None:
        raise TaskError.at(None, "--png", "graphviz 'dot' was not found on PATH; install graphviz "
                                          "(e.g. 'apt-get install graphviz') or use '--format dot' and render it elsewhere")
    out.parent.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([exe, "-Tpng", "-o", str(out)], input=dot_source, text=True, capture_output=True, timeout=120)
    if r.returncode != 0:
        raise TaskError.at(None, "--png", f"graphviz 'dot' failed (exit {r.returncode}): {r.stderr.strip()}")


def main(args) -> int:
    spec = load_task(args.task)
    if args.png:
        check_output("--png", args.png)
    tree = build_tree(spec)
    d = tree_dict(tree.root)
    if args.format == "json":
        print(json.dumps(d, indent=2))
    elif args.format == "dot":
        print(dot_tree(d))
    else:
        print(ascii_tree(d))
    if args.png:
        render_png(dot_tree(d), Path(args.png))
        print(f"wrote {args.png}")
    return 0
