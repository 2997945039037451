"""``bt run TASK`` / ``bt-run TASK``: run one episode headless (or with ``--gui``).

Every run writes a rerun recording (``runs/<task>/<timestamp>-seed<N>.rrd`` unless ``--rerun PATH``;
none with ``--no-log``) and prints its path with the command that opens it. ``--mcap PATH`` also
writes the arm's ROS 2 topics at every physics step (see :mod:`bt_manip.log.ros2`). At the end the
final tree is printed with each node's status, feedback and failure reason.
"""

from __future__ import annotations

import datetime as _dt
import os
import signal
import sys
import threading
from pathlib import Path

from ..errors import TaskError
from ..log.outputs import check_output
from ..log.summary import ticks_text
from ..runner import (
    DEFAULT_TICK_LIMIT_S,
    DEFAULT_WALL_LIMIT_S,
    EXIT_OUTPUT,
    OutputError,
    run_task,
    set_output_errors,
    write_report,
)
from ..spec.loader import load_task
from .common import seconds, stdout_to_stderr


def add_parser(sub, name):
    p = sub.add_parser(name, help="run one episode of a task")
    p.add_argument("task", metavar="TASK", help="task YAML file")
    p.add_argument("--seed", type=int, default=0, help="episode seed (scene randomisation); default 0")
    p.add_argument("--scene", metavar="SCENE", help="run on this scene file instead of the task's")
    p.add_argument("--report", metavar="PATH",
                   help="write the JSON report here ('-': to stdout; the human-readable result then goes to stderr)")
    log = p.add_mutually_exclusive_group()
    log.add_argument("--rerun", metavar="PATH", help="write the rerun recording here (default: runs/<task>/...)")
    log.add_argument("--no-log", action="store_true", help="write no recording")
    p.add_argument("--mcap", metavar="PATH",
                   help="also write the arm's ROS 2 topics (poses, wrench, e-stop) at every physics step as MCAP")
    p.add_argument("--trace", metavar="PATH",
                   help="write one JSON line per tick: TCP, speed and its limit, person distance, forces, e-stop, node")
    p.add_argument("--gui", action="store_true", help="open the pybullet GUI (needs a display)")
    p.add_argument("--quiet", action="store_true",
                   help="leave out the final tree: print only the result (criteria, verdict, failure, safety, files)")
    add_limit_flags(p)
    return p


def add_limit_flags(p) -> None:
    """``--tick-limit-s`` and ``--wall-limit-s`` (shared with ``bt eval``)."""
    p.add_argument("--tick-limit-s", type=seconds, default=DEFAULT_TICK_LIMIT_S, metavar="S",
                   help=f"wall-clock limit on one tick; a tick over it is abandoned and the run fails with "
                        f"TICK_TIME_LIMIT (default {DEFAULT_TICK_LIMIT_S:g}; 0: none)")
    p.add_argument("--wall-limit-s", type=seconds, default=DEFAULT_WALL_LIMIT_S, metavar="S",
                   help=f"wall-clock limit on the episode, plant start-up included; over it the run fails with "
                        f"WALL_TIME_LIMIT (default {DEFAULT_WALL_LIMIT_S:g}; 0: none)")


def default_log_path(task: str, seed: int) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return Path("runs") / task / f"{stamp}-seed{seed}.rrd"


def _terminate_as_interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def main(args) -> int:
    # SIGTERM (a job scheduler, ``timeout``) ends the run like Ctrl-C: the recording is closed properly.
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    if args.seed < 0:
        raise TaskError.at(None, "--seed", f"must be >= 0 (got {args.seed})")
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if args.gui and sys.platform.startswith("linux") and headless:
        raise TaskError.at(None, "--gui", "needs a display (DISPLAY is not set); leave out --gui to run headless")
    spec = load_task(args.task, scene=args.scene)  # references checked against the scene it runs on
    log_path = None
    if not args.no_log:
        log_path = Path(args.rerun) if args.rerun else default_log_path(spec.task, args.seed)
    to_stdout = args.report == "-"
    outputs = [(flag, out) for flag, out in (("--report", None if to_stdout else args.report),
                                              ("--rerun" if args.rerun else "recording", log_path),
                                              ("--mcap", args.mcap), ("--trace", args.trace)) if out is not None]
    for flag, out in outputs:
        check_output(flag, out)  # before the run: a bad path is exit 2, not a lost run
    from ..log.outputs import lock_output, release_outputs

    started = []
    try:
        for flag, out in outputs:
            if flag != "--report":  # written as the run goes: one run at a time (the report is atomic)
                lock_output(flag, out)
        with stdout_to_stderr(to_stdout) as real_stdout:
            return _run(args, spec, log_path, real_stdout, started)
    finally:
        release_outputs(remove_unwritten=not started)


def _run(args, spec, log_path, real_stdout, started: list) -> int:
    observers: list = [_Started(started)]
    if not args.no_log:
        from ..log.recorder import RerunRecorder

        observers.append(RerunRecorder(log_path))
    if args.mcap:
        from ..log.ros2 import McapRecorder

        observers.append(McapRecorder(args.mcap))
    if args.trace:
        from ..log.trace import TraceWriter

        observers.append(TraceWriter(args.trace))
    final = FinalTree()
    observers.append(final)
    report = run_task(spec, seed=args.seed, scene=args.scene, gui=args.gui, observers=observers,
                      tick_limit_s=args.tick_limit_s or None, wall_limit_s=args.wall_limit_s or None,
                      on_abandon=lambda rep: _conclude(rep, args, final, real_stdout))
    return _conclude(report, args, final, real_stdout)


def _conclude(report: dict, args, final: "FinalTree", real_stdout) -> int:
    """Write the report, print the final tree and the result; return the exit code."""
    report_error = None
    if args.report:
        try:
            if args.report == "-":
                real_stdout.write(_json(report))
                real_stdout.flush()
            else:
                write_report(report, args.report)
        except OutputError as exc:
            report_error = str(exc)
            set_output_errors(report, report["output_errors"] + [report_error])
    if not args.quiet:
        print(final.text)
        print()
    _print_result(report, args, report_written=report_error is None)
    return int(report["exit_code"])


def _json(report: dict) -> str:
    import json

    return json.dumps(report, indent=2, default=str) + "\n"


class _Started:
    """Observer that notes that the run began (its output files are then the run's, even empty)."""

    def __init__(self, flag: list):
        self.flag = flag

    def on_start(self, run) -> None:
        self.flag.append(True)

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report: dict) -> None:
        self.flag.append(True)


class FinalTree:
    """Observer that keeps the final tree with statuses and reasons, for printing."""

    text = ""

    def on_start(self, run) -> None:
        pass

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report: dict) -> None:
        self.text = "\n".join(report["final_tree"])
        if run.error:
            label = {"TIMEOUT": "time limit", "INTERRUPTED": "interrupted"}.get(run.status, "exception")
            self.text += f"\n\n{label}: {run.error}"
            trace = getattr(run, "error_trace", None)
            if trace:
                self.text += "\n" + _trace_tail(trace)


def _trace_tail(trace: str, frames: int = 2) -> str:
    """Where a skill or plugin raised: the frames below the last py_trees frame (at most ``frames``)."""
    lines = trace.rstrip().splitlines()
    starts = [i for i, ln in enumerate(lines) if ln.lstrip().startswith("File ")]
    lib = [i for i in starts if "py_trees" in lines[i]]
    ours = [i for i in starts if not lib or i > lib[-1]]
    if not ours:
        return "\n".join("  " + ln for ln in lines[-3:])
    keep = []
    for i in ours[-frames:]:
        end = next((j for j in starts if j > i), len(lines) - 1)
        keep += lines[i:end]
    keep.append(lines[-1])
    return "\n".join("  " + ln.rstrip() for ln in keep)


#: Safety events that start something (their ends and resumes are not counted).
_EVENT_STARTS = ("estop", "protective_stop", "compliance", "reset")


def _event_summary(events: list[dict]) -> list[str]:
    """One line per kind and cause of safety event: how many, and the first (when, where, value)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for ev in events:
        if ev.get("kind") in _EVENT_STARTS:
            groups.setdefault((ev["kind"], ev.get("cause", "")), []).append(ev)
    out = []
    for (kind, cause), evs in sorted(groups.items(), key=lambda kv: kv[1][0]["sim_time_s"]):
        first = evs[0]
        # A collision has no limit: its value (the normal force, possibly 0 N) is in the detail.
        what = f"{first['value']:.3g} against {first['limit']:.3g}" if cause != "collision" else ""
        text = "; ".join(x for x in (what, first.get("detail")) if x)
        out.append(f"  {len(evs)} x {kind.replace('_', ' ')} ({cause}), first at t={first['sim_time_s']:.2f} s in "
                   f"{first.get('node') or '-'}" + (f": {text}" if text else ""))
    return out


def _print_result(report: dict, args, report_written: bool = True) -> None:
    for c in report["criteria"]:
        print(f"criterion {c['name']}: {'ok' if c['ok'] else 'FAILED'} {c['value']}")
    f = report["failure"]
    verdict = "SUCCESS" if report["success"] else "FAILED"
    line = (f"{verdict}: {report['task']} seed {report['seed']}: tree {report['status']}, "
            f"{ticks_text(report)}, {report['sim_time_s']:.2f} s sim, {report['wall_time_s']:.2f} s wall, "
            f"exit {report['exit_code']}")
    print(line)
    if f:
        where = f"{f['node']}: " if f.get("node") else ""
        print(f"failure: {where}{f.get('reason')}: {f.get('message')}")
    s = report["safety"]
    near = s.get("min_human_distance_m")
    print(f"safety: estop {s['estop']}, max TCP speed {s['max_tcp_speed_mps']:.3f} m/s, "
          f"peak wrist force {s['peak_force_n']:.1f} N"
          + (f", nearest person {near:.3f} m" if near is not None else ""))
    for line in _event_summary(s.get("events", [])):
        print(line)
    if args.report and args.report != "-" and report_written:
        print(f"report: {args.report}")
    if report.get("log"):
        print(f"recording: {report['log']}  (open with: rerun {report['log']})")
    if report.get("mcap"):
        print(f"ROS 2 topics: {report['mcap']}  (inspect with: ros2 bag info {report['mcap']}, or open in Foxglove)")
    if report.get("interrupted"):
        print(f"interrupted by {report['interrupted']}: the report and logs hold the run up to here")
    if report.get("abandoned"):
        print(f"abandoned: {report['abandoned']}")
    errors = report.get("output_errors") or []
    for err in errors:
        print(f"error: output incomplete: {err}", file=sys.stderr)
    if errors:
        print(f"exit {EXIT_OUTPUT}: {len(errors)} output{'s' if len(errors) > 1 else ''} could not be written "
              "completely (what was written up to then is kept)", file=sys.stderr)
