"""Cost of the default run recording: the same episodes with and without the rerun recorder.

Prints, side by side from one process, the median wall time of ``run_task`` without observers and
with a :class:`~bt_manip.log.recorder.RerunRecorder` (alternating, same seeds), the ratio, the size
of the recordings, and the same comparison for whole ``bt-run`` processes (``--no-log`` vs the
default recording), which also pays for importing rerun.

    .venv/bin/python bench/bench_logging.py [--reps 5] [--task tasks/pick_cup.yaml] [--cli-reps 3]

Target: the recording costs at most 1.5x the wall time of the same run without it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _in_process(task: Path, reps: int, seeds: list[int], mcap: bool) -> dict:
    import bt_manip
    from bt_manip.log.recorder import RerunRecorder
    from bt_manip.runner import run_task

    spec = bt_manip.load_task(task)
    run_task(spec, seed=seeds[0])  # warm caches (URDF files, imports)
    plain, logged, with_mcap, sizes, cpu_plain, cpu_logged = [], [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(reps):
            for seed in seeds:
                t0, c0 = time.perf_counter(), time.process_time()
                run_task(spec, seed=seed)
                plain.append(time.perf_counter() - t0)
                cpu_plain.append(time.process_time() - c0)
                path = Path(tmp) / f"r{rep}-{seed}.rrd"
                t0, c0 = time.perf_counter(), time.process_time()
                run_task(spec, seed=seed, observers=[RerunRecorder(path)])
                logged.append(time.perf_counter() - t0)
                cpu_logged.append(time.process_time() - c0)  # all threads, rerun's writer included
                sizes.append(path.stat().st_size)
                if mcap:
                    from bt_manip.log.ros2 import McapRecorder

                    t0 = time.perf_counter()
                    run_task(spec, seed=seed, observers=[McapRecorder(Path(tmp) / f"r{rep}-{seed}.mcap")])
                    with_mcap.append(time.perf_counter() - t0)
    out = {"plain": statistics.median(plain), "logged": statistics.median(logged),
           "cpu_plain": statistics.median(cpu_plain), "cpu_logged": statistics.median(cpu_logged),
           "min_plain": min(plain), "min_logged": min(logged),
           "size": statistics.median(sizes), "n": len(plain)}
    if with_mcap:
        out["mcap"] = statistics.median(with_mcap)
    return out


def _cli(task: Path, reps: int) -> tuple[float, float]:
    exe = [sys.executable, "-m", "bt_manip", "run", str(task), "--quiet"]
    plain, logged = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(reps):
            t0 = time.perf_counter()
            subprocess.run(exe + ["--no-log"], cwd=ROOT, capture_output=True, check=False)
            plain.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            subprocess.run(exe + ["--rerun", os.path.join(tmp, f"c{i}.rrd")], cwd=ROOT, capture_output=True,
                           check=False)
            logged.append(time.perf_counter() - t0)
    return statistics.median(plain), statistics.median(logged)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=str(ROOT / "tasks" / "pick_cup.yaml"))
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--cli-reps", type=int, default=3)
    ap.add_argument("--mcap", action="store_true", help="also time --mcap (ROS 2 topics at the control rate)")
    a = ap.parse_args()
    task = Path(a.task)
    seeds = [int(s) for s in a.seeds.split(",")]
    r = _in_process(task, a.reps, seeds, a.mcap)
    print(f"task {task.name}, {r['n']} episodes each (alternating), medians; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores:")
    print(f"  run_task  no log {r['plain']:.3f} s | rerun recording {r['logged']:.3f} s | "
          f"ratio {r['logged'] / r['plain']:.2f}x | recording {r['size'] / 1e6:.2f} MB")
    print(f"  best of {r['n']}: no log {r['min_plain']:.3f} s | rerun recording {r['min_logged']:.3f} s | "
          f"ratio {r['min_logged'] / r['min_plain']:.2f}x (least disturbed by other load)")
    print(f"  CPU time  no log {r['cpu_plain']:.3f} s | rerun recording {r['cpu_logged']:.3f} s | "
          f"ratio {r['cpu_logged'] / r['cpu_plain']:.2f}x (process CPU, all threads)")
    if "mcap" in r:
        print(f"  run_task  --mcap only {r['mcap']:.3f} s | ratio {r['mcap'] / r['plain']:.2f}x")
    if a.cli_reps > 0:
        p, lg = _cli(task, a.cli_reps)
        print(f"  bt-run    --no-log {p:.3f} s | default recording {lg:.3f} s | ratio {lg / p:.2f}x "
              f"({a.cli_reps} processes each, imports included)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
