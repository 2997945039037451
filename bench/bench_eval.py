"""(c) Episodes per CPU-second of ``bt eval``: today's way and this tree's, side by side (target >= 2x).

"Today's way" is the package as of ``--base`` (a git revision, default the commit before this
work), extracted to a temporary directory; "this tree" is the working tree. Both run the real
command (``python -m bt_manip eval TASK -n N -j 1`` with its default ``--record failures``), one
after the other, ``--repeats`` times interleaved. The figure is the whole command's CPU time (user
+ system of it and its worker processes, from ``getrusage`` of the children, process start to exit):
episodes per CPU-second = N / CPU seconds, median of the repeats. The per-episode results must be
the same both ways (seed, outcome, sim time, peak force, final object poses). Both trees' bytecode
is compiled first, as an installed package has it.
"""

from __future__ import annotations

import argparse
import compileall
import io
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from _util import ROOT, env_int, machine, table, target_line

TARGET = 2.0
#: The revision this work started from: bt eval as it was.
BASE = "e4f5cf0"


def extract(rev: str, dest: Path) -> None:
    """The package, tasks and scenes as of ``rev``, into ``dest``."""
    blob = subprocess.run(["git", "archive", rev, "bt_manip", "tasks", "sim", "plugins"], cwd=ROOT,
                          capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(dest)


def run_eval(tree: Path, task: str, episodes: int, workers: int, out: Path, record_dir: Path) -> tuple[dict, float]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "bt_manip", "eval", str(tree / "tasks" / f"{task}.yaml"), "--episodes", str(episodes),
           "--workers", str(workers), "--report", str(out), "--quiet", "--record-dir", str(record_dir)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"bt eval failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return json.loads(out.read_text()), cpu


def outcome(rep: dict) -> list:
    return [(r["seed"], r["success"], r["reason"], r["sim_time_s"], r["peak_force_n"], r["objects"])
            for r in rep["per_episode"]]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="pick_cup,clear_table")
    ap.add_argument("--episodes", default=os.environ.get("BENCH_EVAL_EPISODES", "pick_cup=12,clear_table=3"),
                    help="episodes per task: N, or task=N,task=N")
    ap.add_argument("--repeats", type=int, default=env_int("BENCH_EVAL_REPEATS", 2))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--base", default=BASE, help="git revision of today's way")
    args = ap.parse_args()
    per = dict(kv.split("=") for kv in args.episodes.split(",")) if "=" in args.episodes else {}
    print(f"== (c) bt eval episodes per CPU-second: today's way ({args.base}) and this tree, {args.workers} "
          f"worker(s), default --record failures ==")
    print(f"machine: {machine()}; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    rows, ok = [], True
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        extract(args.base, base)
        trees = {"today": base, "this tree": ROOT}
        for tree in trees.values():  # both with their bytecode, as installed packages have it
            compileall.compile_dir(str(tree / "bt_manip"), quiet=1)
        for task in args.tasks.split(","):
            n = int(per.get(task, args.episodes if not per else 4))
            cpu: dict[str, list[float]] = {k: [] for k in trees}
            results = {}
            for r in range(args.repeats):
                for name in (list(trees) if r % 2 == 0 else list(trees)[::-1]):
                    out = Path(tmp) / f"{task}-{name.replace(' ', '_')}-{r}.json"
                    rep, c = run_eval(trees[name], task, n, args.workers, out, Path(tmp) / "rec" / name / str(r))
                    cpu[name].append(c)
                    results.setdefault(name, outcome(rep))
            same = results["today"] == results["this tree"]
            ok = ok and same
            rate = {k: n / statistics.median(v) for k, v in cpu.items()}
            for k in trees:
                rows.append([task, k, n, " ".join(f"{c:.1f}" for c in cpu[k]), f"{n / rate[k]:.2f}",
                             f"{n / rate[k] / n:.3f}", f"{rate[k]:.2f}", "" if k == "today" else
                             f"{rate[k] / rate['today']:.2f}x", "" if k == "today" else ("yes" if same else "NO")])
            print(table(["task", "way", "episodes", "CPU s per repeat", "median CPU s", "CPU s/episode",
                         "episodes/CPU-s", "speed-up", "same results"], rows))
            rows.clear()
            print(target_line(f"bt eval episodes per CPU-second {task}, this tree / today", rate["this tree"] / rate["today"],
                              ">=", TARGET, "x"), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
