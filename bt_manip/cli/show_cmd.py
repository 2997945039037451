"""``bt show TASK [--format ascii|dot|json] [--png OUT]``: the tree as built, subtrees expanded and
Safety wrappers included. ``bt show REPORT.json``: a finished run's final tree and outcome, from the
report bt-run wrote (``--report``), or an evaluation's summary."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

from ..builder import build_tree
from ..errors import TaskError
from ..log.outputs import check_output
from ..spec.loader import load_task
from ..views import ascii_tree, dot_tree, tree_dict


def add_parser(sub, name):
    p = sub.add_parser(name, help="draw a task's tree (subtrees expanded, Safety wrappers visible), or a run "
                                  "report's final tree (REPORT.json)")
    p.add_argument("task", metavar="TASK", help="a task file, or a run or eval report (.json)")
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


def show_report(path: Path) -> int:
    """Print a run report's final tree and outcome, or an eval report's summary."""
    from .run_cmd import _print_result

    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TaskError.at(None, "TASK", f"cannot read the report {path}: {exc}") from None
    if not isinstance(report, dict):
        raise TaskError.at(None, "TASK", f"{path} is not a bt_manip run or eval report")
    if "per_episode" in report:  # an evaluation
        print(f"{report.get('task')}: {report['successes']}/{report['episodes']} succeeded "
              f"({100 * report['success_rate']:.1f}%, Wilson 95% [{100 * report['wilson95'][0]:.1f}%, "
              f"{100 * report['wilson95'][1]:.1f}%])")
        for reason, n in sorted(report.get("failures_by_reason", {}).items()):
            seeds = [r["seed"] for r in report["per_episode"] if r.get("reason") == reason]
            print(f"  {reason}: {n} (seeds {', '.join(map(str, seeds[:10]))}{', ...' if len(seeds) > 10 else ''})")
        for r in report["per_episode"]:
            if not r.get("success"):
                task = report.get("file") or report.get("task")
                print(f"replay the first failure: bt-run {task} --seed {r['seed']}")
                break
        return 0
    if "final_tree" not in report or "status" not in report:
        raise TaskError.at(None, "TASK", f"{path} is not a bt_manip run report (no 'final_tree'; reports from "
                                         f"bt-run --report have one)")
    print("\n".join(report["final_tree"]))
    print()
    _print_result(report, argparse.Namespace(report=None))
    return 0


def main(args) -> int:
    path = Path(args.task)
    if path.suffix == ".rrd":
        raise TaskError.at(None, "TASK", f"{path} is a rerun recording: open it with 'rerun {path}' (in this "
                                         f"project: .venv/bin/rerun); bt show takes a task file or a report (.json)")
    if path.suffix == ".json":
        if args.png or args.format != "ascii":
            raise TaskError.at(None, "--format" if args.format != "ascii" else "--png",
                               "a report is shown as text only; --format and --png apply to task files")
        return show_report(path)
    spec = load_task(args.task)
    if args.png:
        check_output("--png", args.png)
        if shutil.which("dot") is None:  # before anything is printed
            render_png("", Path(args.png))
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
