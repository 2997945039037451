"""``bt eval TASK --episodes N``: many seeded episodes in parallel, the success rate and why runs fail.

Exit codes: 0 the evaluation completed (whatever the success rate); 1 ``--min-success R`` was given
and the rate is below it; 2 invalid input (task, scene, flags); 4 the report could not be written;
130 / 143 interrupted by SIGINT / SIGTERM (the report is written with every finished episode and
``interrupted`` set).
"""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
import threading

from ..eval import BACKENDS, RECORD_MODES, default_workers, evaluate
from ..log.outputs import check_output
from ..runner import EXIT_SIGINT, EXIT_SIGTERM, write_report
from .common import stdout_to_stderr
from .run_cmd import add_limit_flags


def _rate(text: str) -> float:
    try:
        v = float(text.rstrip("%")) / (100.0 if text.endswith("%") else 1.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate such as 0.9 or 90% (got {text!r})") from None
    return v


def add_parser(sub, name):
    p = sub.add_parser(name, help="evaluate a task over many seeded episodes, in parallel")
    p.add_argument("task", metavar="TASK", help="task YAML file")
    p.add_argument("--episodes", "-n", type=int, required=True, help="number of episodes")
    p.add_argument("--workers", "-j", type=int,
                   help="parallel worker processes (default: all cores; at most the cores unless --force-workers)")
    p.add_argument("--force-workers", action="store_true",
                   help="allow --workers above the number of cores this process may use")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode; episode i uses seed+i (default 0)")
    p.add_argument("--scene", metavar="SCENE", help="run on this scene file instead of the task's")
    p.add_argument("--report", metavar="PATH",
                   help="write the JSON evaluation report here ('-': to stdout; the summary then goes to stderr)")
    p.add_argument("--backend", choices=BACKENDS, default="local",
                   help="local processes (default) or ray (needs bt_manip[ray])")
    p.add_argument("--address", metavar="ADDR", help="ray cluster address (with --backend ray); default: a local ray")
    p.add_argument("--min-success", type=_rate, metavar="R",
                   help="exit 1 when the success rate is below R (0.9 or 90%%)")
    p.add_argument("--record", choices=RECORD_MODES, default="failures",
                   help="keep the rerun recordings of failed episodes (default), of all, or of none")
    p.add_argument("--record-dir", metavar="DIR", help="where recordings go (default runs/<task>/eval-<time>/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (there is none when stderr is not a terminal)")
    add_limit_flags(p)
    return p


def _terminated(signum, frame) -> None:
    # SIGTERM ends the evaluation as Ctrl-C does: the worker processes are killed on the way out
    # (by default SIGTERM would end this process alone and leave them finishing their episodes).
    raise KeyboardInterrupt("SIGTERM")


def main(args) -> int:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    from ..spec.loader import load_task

    load_task(args.task, scene=args.scene)  # bad input (also against --scene) is exit 2 before any episode
    to_stdout = args.report == "-"
    if args.report and not to_stdout:
        check_output("--report", args.report)
    if args.record_dir and args.record != "none":
        check_output("--record-dir", args.record_dir, directory=True)
        from ..log.outputs import lock_output

        lock_output("--record-dir", args.record_dir, directory=True)  # one evaluation per directory
    workers = args.workers
    cores = default_workers()
    if workers is not None and workers > cores and args.backend == "local" and not args.force_workers:
        print(f"--workers {workers}: this process may use {cores} core{'s' if cores > 1 else ''}; using {cores} "
              f"(more workers only share them; --force-workers to run {workers})", file=sys.stderr)
        workers = cores
    with stdout_to_stderr(to_stdout) as real_stdout:
        report = evaluate(
            args.task, args.episodes, seed=args.seed, workers=workers, scene=args.scene,
            backend=args.backend, address=args.address, record=args.record, record_dir=args.record_dir,
            min_success=args.min_success, progress=not args.quiet,
            tick_limit_s=args.tick_limit_s or None, wall_limit_s=args.wall_limit_s or None,
        )
        if to_stdout:
            import json

            real_stdout.write(json.dumps(report, indent=2, default=str) + "\n")
            real_stdout.flush()
        elif args.report:
            write_report(report, args.report)  # OutputError: exit 4, the summary below is not printed
        print_summary(report, args)
    if report["interrupted"]:
        return EXIT_SIGTERM if report["interrupted"] == "SIGTERM" else EXIT_SIGINT
    return 0 if report["passed"] else 1


def print_summary(report: dict, args=None) -> None:
    lo, hi = report["wilson95"]
    s0, s1 = report["seeds"]
    workers = report["workers"] if report["workers"] is not None else "cluster"
    if report.get("interrupted"):
        print(f"interrupted by {report['interrupted']} after {report['episodes']} of "
              f"{report['episodes_requested']} episodes; the figures below are of the finished ones")
    print(f"{report['task']}: {report['successes']}/{report['episodes']} succeeded "
          f"({100 * report['success_rate']:.1f}%, Wilson 95% [{100 * lo:.1f}%, {100 * hi:.1f}%]); "
          f"seeds {s0}-{s1}, {report['backend']} backend, {workers} worker{'' if workers == 1 else 's'}, "
          f"{report['wall_time_s']:.1f} s wall ({report['episodes_per_s']:.2f} episodes/s)")
    if report["failures_by_reason"]:
        rows = {r["seed"]: r for r in report["per_episode"]}
        print("failures:")
        for reason, count in report["failures_by_reason"].items():
            seeds = report["failure_seeds"][reason]
            shown = ", ".join(map(str, seeds[:8])) + (", ..." if len(seeds) > 8 else "")
            first = rows[seeds[0]]
            where = f"{first['node']}: " if first.get("node") else ""
            print(f"  {reason} {count} (seeds {shown}); seed {seeds[0]}: {where}{first.get('message') or ''}")
        first = min(s for seeds in report["failure_seeds"].values() for s in seeds)
        cmd = ["bt-run", report["file"], "--seed", str(first)]
        if args is not None and getattr(args, "scene", None):
            cmd += ["--scene", args.scene]
        print("reproduce: " + " ".join(shlex.quote(c) for c in cmd))
    print(f"safety: {report['estops']} e-stops, peak wrist force "
          + (f"{report['peak_force_n']:.1f} N" if report["peak_force_n"] is not None else "n/a"))
    if report["record_dir"]:
        kept = sum(1 for r in report["per_episode"] if r["log"])
        print(f"recordings: {kept} in {report['record_dir']}")
    if report["min_success"] is not None:
        verdict = "ok" if report["passed"] else "BELOW"
        print(f"min success {100 * report['min_success']:.1f}%: {verdict}")
    if args is not None and args.report and args.report != "-":
        print(f"report: {args.report}")
    sys.stdout.flush()
