"""Run every ``bench/bench_*.py`` in turn, print what each prints, and keep a copy of it all.

Usage: ``python bench/run_all.py [-k SUBSTRING[,SUBSTRING...]]`` (``make bench [BENCH=...]``). Each benchmark runs in its own
process. A missed target is a figure, not an error; a benchmark that crashes makes the exit code 1.
At the end, one table of every target of every benchmark (the ``[target]`` lines they print) and
whether it holds. The whole output is also written to ``runs/bench/latest.txt``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from _util import ROOT, TARGET_PREFIX, machine, table


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", dest="select", default="",
                    help="run only benchmarks whose file name contains this (or one of these, comma-separated)")
    args = ap.parse_args()
    here = Path(__file__).resolve().parent
    wanted = args.select.split(",")
    files = [f for f in sorted(here.glob("bench_*.py")) if any(w in f.name for w in wanted)]
    out_path = ROOT / "runs" / "bench" / "latest.txt"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "unknown"
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    log = [f"bench: {len(files)} benchmarks on {machine()}",
           f"commit {commit}; load average before the run {load}",
           f"command: make bench ({' '.join(sys.argv)})", ""]
    print("\n".join(log), flush=True)
    failed, targets = [], []
    for f in files:
        t0 = time.perf_counter()
        lines = []
        with subprocess.Popen([sys.executable, "-u", str(f)], cwd=ROOT, stdout=subprocess.PIPE, text=True) as proc:
            for line in proc.stdout:  # shown as it comes: some benchmarks take minutes
                print(line, end="", flush=True)
                lines.append(line.rstrip("\n"))
                if line.startswith(TARGET_PREFIX):
                    targets.append((f.stem, line[len(TARGET_PREFIX):].rstrip("\n")))
        took = time.perf_counter() - t0
        footer = f"[{f.name}: exit {proc.returncode}, {took:.1f} s]\n"
        print(footer, flush=True)
        log.append("\n".join(lines) + "\n" + footer)
        if proc.returncode != 0:
            failed.append(f.name)
    if targets:
        rows = []
        for bench, text in targets:
            what, _, rest = text.partition(": ")
            measured, _, verdict = rest.rpartition(": ")
            rows.append([bench, what, measured, verdict])
        held = sum(1 for r in rows if r[3] == "ok")
        summary_table = (f"== every target: {held}/{len(rows)} hold ==\n"
                         + table(["benchmark", "target", "measured (target)", "holds"], rows))
        print(summary_table + "\n")
        log.append(summary_table + "\n")
    summary = f"{len(files) - len(failed)}/{len(files)} benchmarks ran" + (
        f"; failed: {', '.join(failed)}" if failed else "")
    print(summary)
    log.append(summary)
    out_path.write_text("\n".join(log) + "\n", encoding="utf-8")
    print(f"(output kept in {out_path.relative_to(ROOT)})")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
