"""Reports of the same episodes, before and after a change, compared field by field.

``python bench/report_equivalence.py --write DIR`` runs seeds 0-9 (``--seeds``) of pick_cup,
pick_and_place_cup, clear_table and handover_cup (``--tasks``) in this process and writes each
run report as ``DIR/TASK-seedN.json``, without its wall-time fields (the only ones that may differ
between two runs of one episode). ``--against DIR`` runs the same episodes and compares: every
other field must be equal (floats bit for bit). Exit 1 when any report differs. Run the
``--write`` side with the tree before the change on ``PYTHONPATH``, then ``--against`` with the
tree after it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from _util import ROOT, TASKS

import bt_manip

DEFAULT_TASKS = "pick_cup,pick_and_place_cup,clear_table,handover_cup"


def strip_wall(value, root: str = str(ROOT)):
    """The report without its wall-time fields (any key with ``wall`` in its name), and with the
    paths of files in the repository relative to it (two checkouts compare equal)."""
    if isinstance(value, dict):
        return {k: strip_wall(v, root) for k, v in value.items() if "wall" not in k}
    if isinstance(value, (list, tuple)):
        return [strip_wall(v, root) for v in value]
    if isinstance(value, str):
        return value.replace(root + "/", "")
    return value


def diff(a, b, path="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += diff(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in diff(x, y, f"{path}[{i}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", metavar="DIR")
    group.add_argument("--against", metavar="DIR")
    ap.add_argument("--tasks", default=DEFAULT_TASKS)
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1")
    ap.add_argument("--seed-list", help="these seeds instead (comma-separated)")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seed_list.split(",")] if args.seed_list else list(range(args.seeds))
    out = Path(args.write or args.against)
    out.mkdir(parents=True, exist_ok=True)
    bad = 0
    for name in args.tasks.split(","):
        spec = bt_manip.load_task(TASKS / f"{name}.yaml")
        for seed in seeds:
            # Through JSON, as a report file holds it (tuples become lists, as in write_report).
            rep = json.loads(json.dumps(strip_wall(bt_manip.run_task(spec, seed=seed)), default=str))
            f = out / f"{name}-seed{seed}.json"
            if args.write:
                f.write_text(json.dumps(rep, indent=1, sort_keys=True) + "\n")
                print(f"{name} seed {seed}: {rep['status']} exit {rep['exit_code']}", flush=True)
                continue
            d = diff(json.loads(f.read_text()), rep)
            bad += bool(d)
            print(f"{name} seed {seed}: {'same' if not d else 'DIFFERENT: ' + '; '.join(d[:5])}", flush=True)
    if args.against:
        print(f"{bad} of the reports differ" if bad else "every report is the same, field for field (wall times aside)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
