"""(d) The success rate of every task in ``tasks/`` with its Wilson 95 % interval.

``--episodes`` (or ``BENCH_TASK_EPISODES``) episodes per task, seeds 0..N-1, all cores. A modest
default keeps ``make bench`` short; the interval shows how much that count can tell.
"""

from __future__ import annotations

import argparse
import sys

from _util import TASKS, env_int, machine, table

from bt_manip.eval import default_workers, evaluate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=env_int("BENCH_TASK_EPISODES", 10))
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("tasks", nargs="*", help="task files (default: every tasks/*.yaml)")
    args = ap.parse_args()
    files = args.tasks or sorted(str(p) for p in TASKS.glob("*.yaml"))
    print(f"== (d) success rate of every task: {args.episodes} episodes each (seeds 0-{args.episodes - 1}), "
          f"{args.workers} workers ==")
    print(f"machine: {machine()}")
    rows, broken = [], 0
    for f in files:
        try:
            rep = evaluate(f, args.episodes, workers=args.workers)
        except Exception as exc:  # a task that does not load: say so, go on with the others
            rows.append([f.rsplit("/", 1)[-1], "-", "-", "-", f"not run: {exc}".splitlines()[0][:70], "-"])
            broken += 1
            continue
        lo, hi = rep["wilson95"]
        why = ", ".join(f"{k} {v}" for k, v in rep["failures_by_reason"].items()) or "-"
        rows.append([rep["task"], f"{rep['successes']}/{rep['episodes']}", f"{100 * rep['success_rate']:.1f}%",
                     f"[{100 * lo:.1f}%, {100 * hi:.1f}%]", why, f"{rep['episodes_per_s']:.2f}"])
        print(f"  {rep['task']}: {rep['successes']}/{rep['episodes']}", file=sys.stderr)
    print(table(["task", "successes", "rate", "Wilson 95%", "failures by reason", "episodes/s"], rows))
    return 1 if broken else 0


if __name__ == "__main__":
    raise SystemExit(main())
