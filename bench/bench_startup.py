"""Start-up: CPU time of ``bt validate tasks/pick_cup.yaml`` and ``bt-run --help`` (target < 0.4 s),
and of a whole ``bt-run tasks/pick_cup.yaml --no-log`` process against a plain pybullet one (<= 2x).

Each command is a fresh process; its CPU time (user + system, from ``getrusage`` of the children,
process start to exit) is measured ``--repeats`` times, the commands interleaved, and the median
kept. The package's bytecode is compiled first (``compileall``), as an installed package has it:
with ``PYTHONDONTWRITEBYTECODE`` set and no ``__pycache__``, every process would compile the
package's sources again (~0.15 s). For scale, the same for a bare interpreter and for importing
numpy and pybullet alone.

The whole run: ``bt-run tasks/pick_cup.yaml --no-log`` (seed 0) against ``bench/plain_pick.py``, a
script without bt_manip that builds the same scene (floor, table, Panda, the cup where seed 0 puts
it) and runs the episode's number of physics steps with IK, motor command and step at each one
(it picks the cup up), both from process start to exit.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _util import ROOT, TASKS, env_int, machine, table, target_line

TARGET_S = 0.4
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))

COMMANDS = {
    "bt validate tasks/pick_cup.yaml": [sys.executable, "-m", "bt_manip", "validate", str(TASKS / "pick_cup.yaml")],
    "bt-run --help": [sys.executable, "-c", "from bt_manip.cli.main import console_run_main; console_run_main()",
                      "--help"],
    "(python -c pass)": [sys.executable, "-c", "pass"],
    "(python -c 'import numpy, pybullet')": [sys.executable, "-c", "import numpy, pybullet"],
}
TARGETS = ("bt validate tasks/pick_cup.yaml", "bt-run --help")
RUN = "bt-run tasks/pick_cup.yaml --no-log"
PLAIN = "plain pybullet pick (bench/plain_pick.py)"
TARGET_RUN = 2.0


def cpu_of(cmd: list[str]) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed (exit {proc.returncode}): {proc.stderr[-500:]}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=env_int("BENCH_STARTUP_REPEATS", 9))
    args = ap.parse_args()
    compileall.compile_dir(str(ROOT / "bt_manip"), quiet=1)
    run = [sys.executable, "-c", "from bt_manip.cli.main import console_run_main; console_run_main()",
           str(TASKS / "pick_cup.yaml"), "--no-log", "--quiet"]
    with tempfile.TemporaryDirectory() as tmp:  # the episode's steps and cup position, not timed
        subprocess.run(run + ["--report", str(Path(tmp) / "r.json")], cwd=ROOT, env=ENV, capture_output=True)
        rep = json.loads((Path(tmp) / "r.json").read_text())
    steps = round(rep["sim_time_s"] * 240)
    x, y, _ = rep["objects"]["cup"]["initial_position_m"]
    COMMANDS[RUN] = run
    COMMANDS[PLAIN] = [sys.executable, str(ROOT / "bench" / "plain_pick.py"), str(x), str(y), str(steps)]
    print("== start-up: CPU time of commands that run no episode ==")
    print(f"machine: {machine()}; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    times: dict[str, list[float]] = {k: [] for k in COMMANDS}
    for k in COMMANDS:  # once each, not counted: the file cache
        cpu_of(COMMANDS[k])
    for r in range(args.repeats):
        names = list(COMMANDS)
        names = names[r % len(names):] + names[:r % len(names)]
        for k in names:
            times[k].append(cpu_of(COMMANDS[k]))
    rows = [[k, f"{statistics.median(v):.3f}", f"{min(v):.3f}", f"{max(v):.3f}"] for k, v in times.items()]
    print(table(["command", f"median CPU s ({args.repeats} runs)", "min", "max"], rows))
    for k in TARGETS:
        print(target_line(f"start-up CPU {k}", statistics.median(times[k]), "<=", TARGET_S, " s"))
    ratio = statistics.median(times[RUN]) / statistics.median(times[PLAIN])
    print(f"whole pick_cup process ({steps} physics steps): bt-run {statistics.median(times[RUN]):.2f} s, plain "
          f"{statistics.median(times[PLAIN]):.2f} s CPU")
    print(target_line("bt-run pick_cup process CPU / plain pybullet pick process", ratio, "<=", TARGET_RUN, "x"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
