"""(c) Episodes per second of ``bt eval`` with 1 and 2 workers, side by side.

Runs the real command (``python -m bt_manip eval TASK -n N -j K``) and reports two rates: the
evaluation's own (``episodes_per_s`` in its report: workers started, episodes run, results in) and
end to end (the whole command, interpreter start-up and task loading included).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _util import ROOT, TASKS, env_int, machine, table


def run_eval(task: str, episodes: int, workers: int, out: Path) -> tuple[dict, float]:
    cmd = [sys.executable, "-m", "bt_manip", "eval", task, "--episodes", str(episodes), "--workers",
           str(workers), "--report", str(out), "--quiet", "--record", "none"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"bt eval failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return json.loads(out.read_text()), wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=str(TASKS / "pick_cup.yaml"))
    ap.add_argument("--episodes", type=int, default=env_int("BENCH_EVAL_EPISODES", 16))
    args = ap.parse_args()
    print(f"== (c) bt eval throughput: {Path(args.task).name}, {args.episodes} episodes, 1 and 2 workers ==")
    print(f"machine: {machine()}")
    rows, rates, results = [], {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            rep, wall = run_eval(args.task, args.episodes, workers, Path(tmp) / f"w{workers}.json")
            rates[workers] = rep["episodes_per_s"]
            results[workers] = [(r["seed"], r["success"], r["sim_time_s"]) for r in rep["per_episode"]]
            mean_ep = sum(r["wall_time_s"] for r in rep["per_episode"]) / rep["episodes"]
            rows.append([workers, rep["episodes"], f"{rep['successes']}/{rep['episodes']}",
                         f"{rep['wall_time_s']:.2f}", f"{rep['episodes_per_s']:.2f}", f"{wall:.2f}",
                         f"{args.episodes / wall:.2f}", f"{mean_ep:.3f}"])
    print(table(["workers", "episodes", "successes", "eval s", "episodes/s", "command s",
                 "episodes/s end-to-end", "mean episode s"], rows))
    same = results[1] == results[2]
    print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x; results identical across worker counts: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
