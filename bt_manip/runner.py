"""Run one episode: tick the tree on sim time, step the plant between ticks, judge and report.

Loop: ``tree.tick()`` then ``plant.step(substeps)`` until the root is not RUNNING or the task's
sim-time limit is reached. Observers (logs, traces) see every tick and the end of the run, however
it ends: success, failure, emergency stop, an exception in a skill or plugin, or Ctrl-C.

Exit codes (``report["exit_code"]``): 0 the tree succeeded and every criterion holds; 1 the task
failed (also: a skill or plugin raised, a tick or the episode ran over its wall-clock limit);
2 invalid input (raised as :class:`~bt_manip.errors.TaskError` before anything runs); 3 emergency
stop; 4 an output the run was asked for (recording, trace, MCAP, report) could not be written
completely; 130 / 143 interrupted by SIGINT / SIGTERM. The command line adds 70 for an internal
error (a bug in bt_manip).
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import py_trees
from py_trees.common import Status

from .builder import build_tree, setup_tree
from .context import RunContext, reason_of
from .errors import TaskError
from .plant.scene import LoadedScene, load_scene
from .spec.task import TaskSpec
from .views import final_tree_lines

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_ESTOP, EXIT_OUTPUT = 0, 1, 2, 3, 4
#: A bug in bt_manip (``internal error``), as sysexits' EX_SOFTWARE.
EXIT_INTERNAL = 70
EXIT_SIGINT, EXIT_SIGTERM = 130, 143

#: Default wall-clock limit on one tick of the tree (s): ticks take milliseconds; this only ends
#: a skill or plugin that never returns.
DEFAULT_TICK_LIMIT_S = 30.0
#: Default wall-clock limit on one episode, plant start-up included (s).
DEFAULT_WALL_LIMIT_S = 900.0
#: After SIGINT or SIGTERM, how long the tick under way may go on before it is abandoned (s).
SIGNAL_GRACE_S = 0.25
#: How long after the first attempt to abandon stuck code the process gives up and exits (s).
ABANDON_AFTER_S = 5.0


class Observer(Protocol):
    """Something that watches a run (a recorder, a trace writer)."""

    def on_start(self, run: "Run") -> None: ...

    def on_tick(self, run: "Run") -> None: ...

    def on_end(self, run: "Run", report: dict) -> None: ...


@dataclass
class Run:
    """The state of one episode, visible to observers."""

    task: TaskSpec
    seed: int
    scene: LoadedScene | None
    plant: Any
    tree: py_trees.trees.BehaviourTree
    ctx: RunContext
    #: Ticks completed (the tree's tick returned).
    tick: int = 0
    #: The 1-based number of the tick that was under way when the run ended (an exception in a
    #: skill or plugin, or a second Ctrl-C), or None when every tick begun had completed.
    ended_in_tick: int | None = None
    started_wall: float = field(default_factory=time.perf_counter)
    status: str = "RUNNING"
    error: str | None = None
    #: The tree path of the node whose code raised, when a skill or plugin raised.
    error_node: str | None = None
    #: ``SIGINT`` or ``SIGTERM`` when a signal ended the run.
    signal: str | None = None
    #: ``TICK_TIME_LIMIT`` or ``WALL_TIME_LIMIT`` when a wall-clock limit ended the run.
    limit: str | None = None
    limit_message: str | None = None
    #: ``setup`` when the run ended before its first tick (starting the plant, a node's setup()).
    phase: str = "run"
    #: Outputs (observers) that failed to write, one line each: the run's logs are incomplete.
    output_errors: list[str] = field(default_factory=list)
    broken_observers: set[int] = field(default_factory=set)

    @property
    def sim_time(self) -> float:
        return self.ctx.clock.now()

    def acknowledge_estop(self, by: str = "api") -> bool:
        """The operator resets a latched emergency stop (between ticks, e.g. from an observer's
        ``on_tick``); see :mod:`bt_manip.safety.operator`. True when no stop is latched afterwards."""
        return self.ctx.acknowledge_estop(by)


def resolve_scene(task: TaskSpec, scene_override: str | Path | None) -> LoadedScene | None:
    if scene_override is not None:
        p = Path(scene_override)
        if not p.exists():
            raise TaskError.at(None, "--scene", f"scene file not found: {scene_override} (tried {p.resolve()})")
        return load_scene(p)
    if task.scene is not None:
        return load_scene(task.scene)
    return None


def check_scene(task: TaskSpec, scene: LoadedScene, label: str) -> None:
    """Raise :class:`TaskError` when ``task`` does not fit ``scene``, a scene it was not loaded
    against: the checks and messages of ``load_task(file, scene=...)`` (``bt-run --scene``), i.e.
    the objects skills and criteria name and the handover partner ``handed_over`` needs."""
    from .spec.loader import scene_diagnostics, sort_diagnostics
    from .yamlpos import load

    doc = load(task.file)
    diags = scene_diagnostics(task.tree, task.success, scene, label, doc, safety=task.safety,
                              initial=dict(task.blackboard), registry=task.registry)
    if diags:
        raise TaskError(sort_diagnostics(diags, list(task.files)))


def _failing_node(exc: BaseException) -> str | None:
    """The deepest behaviour on the traceback of an exception raised during a tick."""
    node = None
    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, py_trees.behaviour.Behaviour):
            node = getattr(obj, "bt_path", obj.name)
        tb = tb.tb_next
    return node


def _running_node(frame) -> str | None:
    """The innermost behaviour on a thread's stack (``frame``: its current frame)."""
    while frame is not None:
        obj = frame.f_locals.get("self")
        if isinstance(obj, py_trees.behaviour.Behaviour):
            return getattr(obj, "bt_path", obj.name)
        frame = frame.f_back
    return None


def _objects(plant) -> dict:
    if plant is None:
        return {}
    out = {}
    for name, o in plant.objects.items():
        pos, orn = plant.true_pose(name)
        out[name] = {
            "position_m": np.round(pos, 5).tolist(),
            "orientation_xyzw": np.round(orn, 5).tolist(),
            "initial_position_m": np.round(o.initial_pos, 5).tolist(),
        }
    return out


def run_task(
    task: TaskSpec,
    seed: int = 0,
    *,
    scene: str | Path | None = None,
    gui: bool = False,
    observers: list[Observer] | None = None,
    tick_limit_s: float | None = DEFAULT_TICK_LIMIT_S,
    wall_limit_s: float | None = DEFAULT_WALL_LIMIT_S,
    on_abandon: Callable[[dict], None] | None = None,
) -> dict:
    """Run one episode and return its report (see :func:`make_report`); ``report["exit_code"]`` is set.

    ``scene`` runs the task on another scene file than its own; the task is checked against it
    first, as ``bt-run --scene`` does: a task that names objects the scene lacks (or criteria it
    cannot judge) raises :class:`TaskError` with the loader's messages before the plant is built.

    ``tick_limit_s`` bounds the wall time of one tick, ``wall_limit_s`` that of the episode from
    the start of the plant (None or 0: no limit); a run over either ends with status TIMEOUT and
    the reason ``TICK_TIME_LIMIT`` or ``WALL_TIME_LIMIT`` (see :class:`RunGuard`). SIGINT and
    SIGTERM end the run within :data:`SIGNAL_GRACE_S` (status INTERRUPTED, exit code 130 or 143).
    A node whose ``setup()`` raises ends the run before its first tick with status ERROR, the node
    and the exception in ``failure``; the observers still see the start and the end.

    Code that swallows the interruption again and again is left running: the watchdog then ends
    the run itself (the observers' ``on_end``), calls ``on_abandon(report)`` (the command line
    writes and prints the report there) and exits the process with the report's exit code.
    """
    from .plant.plant import Plant
    from .skills.base import SetupError

    for name, v in (("tick_limit_s", tick_limit_s), ("wall_limit_s", wall_limit_s)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise TaskError.at(None, "--" + name.replace("_", "-"), f"must be a number of seconds >= 0 (got {v!r})")
    observers = list(observers or [])
    loaded = resolve_scene(task, scene)
    if scene is not None and loaded is not None:
        check_scene(task, loaded, str(scene))
    plant = None
    t0 = time.perf_counter()  # the episode's wall time counts from here: plant start-up included
    guard = RunGuard(tick_limit_s, wall_limit_s)
    with guard:
        try:
            try:
                plant = Plant(loaded, seed=seed, gui=gui) if loaded is not None else None
            except (KeyboardInterrupt, RunLimitExceeded) as exc:  # e.g. settling that never ends
                guard.acknowledge()
                tree = build_tree(task)
                run = Run(task, seed, loaded, None, tree, tree.bt_run, started_wall=t0)
                _ended(run, exc, in_tick=False, during="while starting the plant")
                return _finish(run, observers, guard, start=True)
            tree = build_tree(task)
            run = Run(task, seed, loaded, plant, tree, tree.bt_run, started_wall=t0)
            try:
                setup_tree(tree, plant)
            except SetupError as exc:
                raise TaskError.at(None, "tree", str(exc)) from None
            except (Exception, KeyboardInterrupt, RunLimitExceeded) as exc:  # a plugin's setup() raised
                guard.acknowledge()
                _ended(run, exc, in_tick=False, during="in setup()")
                return _finish(run, observers, guard, start=True)
            guard.last_words = lambda exc, in_tick: _last_words(run, observers, exc, in_tick, on_abandon)
            return _execute(run, observers, guard)
        finally:
            if plant is not None:
                plant.close()


def _last_words(run: Run, observers: list[Observer], exc: BaseException, in_tick: bool,
                on_abandon: Callable[[dict], None] | None) -> int:
    """End ``run`` from the watchdog thread while the main thread is stuck: the report, the
    observers' ends, ``on_abandon``; return the exit code."""
    _ended(run, exc, in_tick=in_tick)
    if run.error_node is None and in_tick:  # the exception was never raised: look at the stuck stack
        run.error_node = _running_node(sys._current_frames().get(threading.main_thread().ident))
        if run.limit_message:
            run.error = f"{run.error_node}: {run.limit_message}" if run.error_node else run.limit_message
    report = make_report(run, False)
    _notify(observers, "on_end", run, report)
    for err in report.pop("observer_errors", []):
        run.output_errors.append(err)
    set_output_errors(report, run.output_errors)
    where = f"in tick {run.tick + 1}" if in_tick else f"after tick {run.tick} (a physics step)"
    report["abandoned"] = (f"the code running {where} did not give way to the interruption; "
                           "the watchdog wrote this report beside it and ended the process")
    if on_abandon is not None:
        on_abandon(report)
    return int(report["exit_code"])


def _ended(run: Run, exc: BaseException, *, in_tick: bool, during: str = "") -> None:
    """Set the run's status, error and failing node from the exception that ended it."""
    run.ended_in_tick = run.tick + 1 if in_tick else None
    if during:
        run.phase = "setup"
    if isinstance(exc, KeyboardInterrupt):
        name = str(exc.args[0]) if exc.args else "SIGINT"
        run.status = "INTERRUPTED"
        run.signal = name if name in ("SIGINT", "SIGTERM") else "SIGINT"
        run.error = (f"interrupted ({name})" if name != "SIGINT" else "interrupted by the user (Ctrl-C)")
        if during:
            run.error += f" {during}"
        return
    node = _failing_node(exc)
    run.error_node = node
    where = f"{node}: " if node else ""
    if isinstance(exc, RunLimitExceeded):
        run.status = "TIMEOUT"
        run.limit = exc.reason
        run.limit_message = exc.message + (f" ({during})" if during else "")
        run.error = f"{where}{run.limit_message}"
        return
    run.status = "ERROR"
    run.error = f"{where}{type(exc).__name__}{' ' + during if during else ''}: {exc}"
    run.error_trace = traceback.format_exc()  # type: ignore[attr-defined]


def _notify(observers: list[Observer], method: str, run: Run, *args) -> None:
    """Call ``method`` of every observer; one that raises is noted in ``run.output_errors`` and
    gets no more ticks (its ``on_end`` is still called, so it can close its file)."""
    for ob in observers:
        if method == "on_tick" and id(ob) in run.broken_observers:
            continue
        try:
            getattr(ob, method)(run, *args)
        except Exception as exc:  # a log that cannot be written must not end or hide the run
            run.broken_observers.add(id(ob))
            run.output_errors.append(f"{_observer_name(ob)}: {_error_text(exc)}")


def _observer_name(ob) -> str:
    path = getattr(ob, "path", None)
    return f"{type(ob).__name__} ({path})" if path is not None else type(ob).__name__


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror}" + (f": {exc.filename}" if exc.filename else "")
    return f"{type(exc).__name__}: {exc}"


def _finish(run: Run, observers: list[Observer], guard: RunGuard, *, start: bool = False) -> dict:
    with guard.quiet():
        if start:
            _notify(observers, "on_start", run)
        report = make_report(run, run.status == "TIMEOUT" and run.limit is None)
        _notify(observers, "on_end", run, report)
        for err in report.get("observer_errors", []):  # an observer's own account of what it lost
            if err not in run.output_errors:
                run.output_errors.append(err)
        report.pop("observer_errors", None)
        set_output_errors(report, run.output_errors)
    return report


def set_output_errors(report: dict, errors: list[str]) -> None:
    """Record outputs that could not be written completely; the exit code becomes
    :data:`EXIT_OUTPUT` unless it says an e-stop or a signal (those take precedence)."""
    report["output_errors"] = list(errors)
    if errors and report["exit_code"] in (EXIT_OK, EXIT_FAILED):
        report["exit_code"] = EXIT_OUTPUT


def _execute(run: Run, observers: list[Observer], guard: RunGuard) -> dict:
    task, plant, tree = run.task, run.plant, run.tree
    tick_dt = 1.0 / task.tick_hz
    substeps = max(1, int(round(tick_dt / plant.dt))) if plant is not None else 0
    with guard.quiet():
        _notify(observers, "on_start", run)
    in_tick = False
    try:
        while True:
            guard.check()
            in_tick = True
            guard.begin_tick(run.tick + 1)
            tree.tick()
            guard.end_tick()
            run.tick += 1
            in_tick = False
            with guard.quiet():
                _notify(observers, "on_tick", run)
            if tree.root.status != Status.RUNNING:
                break
            if run.sim_time + 1e-9 >= task.max_sim_time_s:
                run.status = "TIMEOUT"
                tree.root.stop(Status.INVALID)
                break
            if plant is not None:
                plant.step(substeps)
            else:
                run.ctx.clock.advance(tick_dt)
        if run.status != "TIMEOUT":
            run.status = tree.root.status.name
    except (KeyboardInterrupt, RunLimitExceeded, Exception) as exc:  # a skill or plugin raised, a limit, a signal
        guard.acknowledge()
        _ended(run, exc, in_tick=in_tick)
    finally:
        guard.acknowledge()
    return _finish(run, observers, guard)


class RunLimitExceeded(BaseException):
    """A tick or the episode ran over its wall-clock limit: raised in the main thread, inside the
    stuck code, by :class:`RunGuard`. A ``BaseException`` (like ``KeyboardInterrupt``), so a
    plugin's ``except Exception`` does not swallow it. ``reason`` is ``TICK_TIME_LIMIT`` or
    ``WALL_TIME_LIMIT``."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason
        self.message = message


def _signal_exit(name: str | None) -> int:
    return EXIT_SIGTERM if name == "SIGTERM" else EXIT_SIGINT


class RunGuard:
    """The wall-clock limits of one episode and its handling of SIGINT and SIGTERM.

    A watchdog thread watches the time of the tick under way and of the whole episode (plant
    start-up included), and the signals (through :func:`signal.set_wakeup_fd`, so it learns of a
    signal even while the main thread is blocked in ``time.sleep``). When a limit is passed, or
    :data:`SIGNAL_GRACE_S` after SIGINT/SIGTERM, it sends SIGALRM to the main thread, whose
    handler raises :class:`RunLimitExceeded` or ``KeyboardInterrupt(signal name)`` inside the
    stuck code: the tick is abandoned and the run ends with a report. At a tick boundary a signal
    ends the run at once; a second signal ends it at once wherever it is. The runner marks the
    stretches where nothing may be cut (observers writing logs, see :meth:`quiet`): there the
    watchdog waits. Code that swallows the exception again and again (``except BaseException`` in a
    loop) cannot be abandoned: :data:`ABANDON_AFTER_S` after the first attempt the watchdog writes
    the report itself (``last_words``) and ends the process, so a run is always bounded. Native code
    that never returns and holds the GIL stops every Python thread, the watchdog's too: that one
    only a process boundary ends (``bt eval`` kills such a worker).

    Off the main thread (where Python runs no signal handlers) the guard installs nothing and the
    limits are checked at tick boundaries only.
    """

    def __init__(self, tick_limit_s: float | None, wall_limit_s: float | None):
        self.tick_limit_s = tick_limit_s or None
        self.wall_limit_s = wall_limit_s or None
        self.t0 = time.monotonic()
        self.tick_no = 0
        self.tick_started: float | None = None
        self.interruptible = True
        self.signal_name: str | None = None
        self.signal_at: float | None = None
        self.handled = 0
        self.fired: BaseException | None = None
        self.done = False
        self.main = threading.current_thread() is threading.main_thread()
        self._main_ident = threading.main_thread().ident
        self._previous: dict = {}
        self._wakeup = (None, None)
        self._old_wakeup = -1
        self._thread: threading.Thread | None = None
        self._ending = threading.Lock()
        #: Set when the watchdog gave up on the main thread and writes the report itself.
        self.abandoning = False
        #: ``last_words(exc, in_tick) -> exit code``: ends the run from the watchdog thread (the
        #: report, the observers' ends), for code that cannot be abandoned; set by the runner.
        self.last_words = None

    # -- installation ------------------------------------------------------------------------
    def __enter__(self) -> "RunGuard":
        if self.main:
            for sig in (signal.SIGINT, signal.SIGTERM):
                prev = signal.getsignal(sig)
                if prev is signal.SIG_IGN:  # e.g. an eval worker: Ctrl-C is its parent's to handle
                    continue
                self._previous[sig] = signal.signal(sig, self._on_signal)
            self._previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, self._on_alarm)
            r, w = os.pipe()
            os.set_blocking(r, False)
            os.set_blocking(w, False)
            self._wakeup = (r, w)
            try:
                self._old_wakeup = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
            except ValueError:
                self._old_wakeup = -1
        self._thread = threading.Thread(target=self._watch, name="bt_manip-watchdog", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.done = True
        self.interruptible = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.main:
            try:
                signal.set_wakeup_fd(self._old_wakeup)
            except ValueError:
                pass
            for sig, prev in self._previous.items():
                signal.signal(sig, prev if prev is not None else signal.SIG_DFL)
            self._previous.clear()
            for fd in self._wakeup:
                if fd is not None:
                    os.close(fd)
            self._wakeup = (None, None)

    # -- what the runner calls -----------------------------------------------------------------
    def begin_tick(self, n: int) -> None:
        self.tick_no = n
        self.tick_started = time.monotonic()

    def end_tick(self) -> None:
        self.tick_started = None

    def check(self) -> None:
        """At a tick boundary: raise a pending signal or a passed limit."""
        if self.fired is None:
            if self.signal_name is not None:
                self.fired = KeyboardInterrupt(self.signal_name)
            else:
                self.fired = self._due(time.monotonic())
        if self.fired is not None:
            raise self._fresh()

    def quiet(self) -> "_Quiet":
        """``with guard.quiet():`` a stretch the watchdog must not cut (observers writing)."""
        return _Quiet(self)

    def acknowledge(self) -> None:
        """The run is ending: no more interruptions. When the watchdog has already given up on
        the stuck code and is writing the report itself, the main thread waits for the exit."""
        with self._ending:
            self.interruptible = False
            self.done = True
            if self.abandoning:
                while True:
                    time.sleep(60)

    # -- signals ---------------------------------------------------------------------------------
    def _on_signal(self, signum, frame) -> None:
        self.handled += 1
        if self.signal_name is None:
            self.signal_name = signal.Signals(signum).name
            self.signal_at = time.monotonic()
        elif self.handled >= 2 and self.interruptible and not self.done:
            self.fired = KeyboardInterrupt(self.signal_name)
            raise self._fresh()

    def _on_alarm(self, signum, frame) -> None:
        if self.fired is not None and self.interruptible and not self.done:
            raise self._fresh()

    def _fresh(self) -> BaseException:
        f = self.fired
        if isinstance(f, RunLimitExceeded):
            return RunLimitExceeded(f.reason, f.message)
        return KeyboardInterrupt(*f.args)

    def _due(self, now: float) -> BaseException | None:
        if self.signal_at is not None and now - self.signal_at >= SIGNAL_GRACE_S:
            return KeyboardInterrupt(self.signal_name)
        if self.wall_limit_s is not None and now - self.t0 >= self.wall_limit_s:
            return RunLimitExceeded("WALL_TIME_LIMIT", f"the episode ran {now - self.t0:.1f} s of wall time, over "
                                                       f"wall_limit_s = {self.wall_limit_s:g} s")
        started = self.tick_started
        if self.tick_limit_s is not None and started is not None and now - started >= self.tick_limit_s:
            return RunLimitExceeded("TICK_TIME_LIMIT", f"tick {self.tick_no} did not return within tick_limit_s = "
                                                       f"{self.tick_limit_s:g} s of wall time; it was abandoned")
        return None

    def _read_wakeup(self, timeout: float) -> None:
        r = self._wakeup[0]
        if r is None:
            time.sleep(timeout)
            return
        ready, _, _ = select.select([r], [], [], timeout)
        if not ready:
            return
        try:
            data = os.read(r, 256)
        except (BlockingIOError, OSError):
            return
        for signum in data:
            if signum in (signal.SIGINT, signal.SIGTERM) and signum in self._previous and self.signal_name is None:
                self.signal_name = signal.Signals(signum).name
                self.signal_at = time.monotonic()

    def _watch(self) -> None:
        first_kick = last_kick = None
        while not self.done:
            self._read_wakeup(0.05)
            if self.done:
                return
            now = time.monotonic()
            if self.fired is None:
                self.fired = self._due(now)
            if self.fired is None or not self.main or not self.interruptible:
                continue
            if last_kick is None or now - last_kick >= 0.25:
                try:
                    signal.pthread_kill(self._main_ident, signal.SIGALRM)
                except (OSError, ProcessLookupError):
                    return
                last_kick = now
                first_kick = first_kick or now
            if now - first_kick >= ABANDON_AFTER_S:
                self._abandon()

    def _abandon(self) -> None:
        """Give up on the main thread: write the report from here (``last_words``), then exit."""
        with self._ending:
            if self.done:  # the main thread got out after all
                return
            self.abandoning = True
        f = self.fired
        what = f.message if isinstance(f, RunLimitExceeded) else f"interrupted ({f.args[0] if f.args else 'SIGINT'})"
        where = f" in tick {self.tick_no}" if self.tick_started is not None else ""
        sys.stderr.write(f"error: {what}; the code running{where} could not be stopped within "
                         f"{ABANDON_AFTER_S:g} s (it catches the interruption again and again): writing the "
                         f"report from the watchdog and exiting\n")
        sys.stderr.flush()
        code = EXIT_FAILED if isinstance(f, RunLimitExceeded) else _signal_exit(f.args[0] if f.args else None)
        try:
            if self.last_words is not None:
                code = self.last_words(f, self.tick_started is not None)
        except BaseException as exc:  # noqa: BLE001 - the process ends either way
            sys.stderr.write(f"error: the report could not be written: {type(exc).__name__}: {exc}\n")
        finally:
            for stream in (sys.stdout, sys.stderr):
                try:
                    stream.flush()
                except (OSError, ValueError):
                    pass
            os._exit(code)


class _Quiet:
    __slots__ = ("guard", "was")

    def __init__(self, guard: RunGuard):
        self.guard = guard

    def __enter__(self):
        self.was = self.guard.interruptible
        self.guard.interruptible = False
        return self

    def __exit__(self, *exc) -> None:
        self.guard.interruptible = self.was


def make_report(run: Run, timed_out: bool) -> dict:
    """The run report. Besides the outcome (``status``, ``success``, ``exit_code``, ``failure``,
    ``criteria``), ``ticks`` counts the ticks that completed, and ``ended_in_tick`` is the 1-based
    number of the tick under way when the run ended (status ERROR: a skill or plugin raised in it;
    INTERRUPTED: a second Ctrl-C), None when the run ended between ticks. A run whose first tick
    raised has ``ticks`` 0 and ``ended_in_tick`` 1. ``interrupted`` is ``SIGINT`` or ``SIGTERM``
    when a signal ended the run (status INTERRUPTED, exit code 130 or 143), else None; a run over
    a wall-clock limit has status TIMEOUT and the failure reason ``TICK_TIME_LIMIT`` (its node: the
    one whose code was running) or ``WALL_TIME_LIMIT``. ``phase`` is ``setup`` for a run that ended
    before its first tick (while the plant started, or in a node's ``setup()``), else ``run``. ``output_errors`` lists the outputs that
    could not be written completely (exit code 4). ``abandoned`` is set (a sentence) when the code
    under way would not give way to the interruption and the watchdog wrote the report beside it
    (see :class:`RunGuard`). ``final_tree`` is the tree with each node's last
    status, feedback and reason, one line per node, as bt-run prints it (``bt show REPORT.json``)."""
    task, plant, ctx = run.task, run.plant, run.ctx
    criteria = []
    if plant is not None and run.status not in ("ERROR",):
        for c in task.success:
            ct = task.registry.criterion(c.kind)
            try:
                ok, measured = ct.evaluate(c.spec, plant)
            except Exception as exc:  # a plugin's criterion that raises: judged failed, the report kept
                ok, measured = False, {"error": f"{type(exc).__name__}: {exc}"}
            criteria.append({"name": c.kind, "ok": bool(ok), "value": measured,
                             "spec": c.spec.model_dump(mode="json")})
    monitor = ctx.monitor
    estop = monitor is not None and monitor.estopped
    tree_ok = run.status == "SUCCESS"
    success = tree_ok and all(c["ok"] for c in criteria) and not estop
    failure = None
    if run.status == "ERROR":
        failure = {"node": run.error_node, "reason": "EXCEPTION", "message": run.error}
    elif run.status == "INTERRUPTED":
        failure = {"node": None, "reason": "INTERRUPTED", "message": run.error}
    elif run.limit is not None:
        failure = {"node": run.error_node or "tree", "reason": run.limit, "message": run.limit_message}
    elif timed_out:
        failure = {"node": "tree", "reason": "SIM_TIME_LIMIT",
                   "message": f"tree still running after max_sim_time_s = {task.max_sim_time_s} s"}
    elif not tree_ok:
        last = ctx.failures[-1].to_dict() if ctx.failures else None
        failure = last or {"node": getattr(run.tree.root, "bt_path", "tree"),
                           "reason": reason_of(run.tree.root) or "FAILURE", "message": "tree failed"}
    elif not success:
        bad = [c["name"] for c in criteria if not c["ok"]]
        failure = {"node": "success", "reason": "CRITERIA",
                   "message": f"tree succeeded but criteria failed: {', '.join(bad)}"}
    if estop:
        exit_code = EXIT_ESTOP
        if failure is None or failure.get("reason") != "ESTOP":
            ev = monitor.estop
            failure = {"node": ev.node, "reason": "ESTOP", "message": str(ev)}
    elif success:
        exit_code = EXIT_OK
    else:
        exit_code = EXIT_FAILED
    if run.status == "INTERRUPTED":
        exit_code = _signal_exit(run.signal)
    return {
        "task": task.task,
        "file": task.file,
        "scene": str(run.scene.path) if run.scene else None,
        "seed": run.seed,
        "status": run.status,
        "success": success,
        "exit_code": exit_code,
        "criteria": criteria,
        "failure": failure,
        "failures": [f.to_dict() for f in ctx.failures],
        "ticks": run.tick,
        "ended_in_tick": run.ended_in_tick,
        "interrupted": run.signal,
        "phase": run.phase,
        "sim_time_s": round(run.sim_time, 4),
        "wall_time_s": round(time.perf_counter() - run.started_wall, 4),
        "safety": monitor.report() if monitor else {"estop": False, "events": [], "max_tcp_speed_mps": 0.0,
                                                    "peak_force_n": 0.0, "min_human_distance_m": None},
        "objects": _objects(plant),
        "final_tree": _final_tree(run),
        "log": None,
        "output_errors": list(run.output_errors),
    }


class OutputError(Exception):
    """An output file could not be written (a full disk, a removed directory): exit code 4."""

    exit_code = EXIT_OUTPUT


def _final_tree(run: Run) -> list[str]:
    if getattr(run, "tree", None) is None:
        return []
    lines = final_tree_lines(run.tree.root, run.error_node)
    if run.limit is not None:  # the node whose tick was abandoned: its mark says why
        lines = [ln.replace("[EXC ]", "[TIME]").replace("<- EXCEPTION", f"<- {run.limit}") for ln in lines]
    return lines


def write_report(report: dict, path: str | Path, flag: str = "--report") -> None:
    """Write ``report`` as JSON to ``path`` atomically: a temporary file in the same directory,
    flushed to disk, then renamed over ``path``; a reader (or another run writing the same path)
    sees the old file or the new one, never a part. ``-`` writes to stdout. Raises
    :class:`OutputError` naming ``flag`` when it cannot be written; ``path`` is then unchanged."""
    text = json.dumps(report, indent=2, default=str) + "\n"
    if str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    try:
        write_atomic(path, text.encode("utf-8"))
    except OSError as exc:
        raise OutputError(f"{flag}: cannot write {path}: {exc.strerror or exc} (the file is unchanged)") from None


def write_atomic(path: str | Path, data: bytes) -> None:
    """``data`` to ``path`` through a temporary file in its directory and :func:`os.replace`.

    A symbolic link is followed (the file it names is replaced, the link kept). A path that is not
    a regular file (a device such as ``/dev/stdout``, a pipe) is written in place: renaming over
    it would replace the device node."""
    path = Path(path)
    if path.is_symlink():
        path = path.resolve()
    if path.exists() and not path.is_file():
        with open(path, "wb") as f:
            f.write(data)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = path.stat().st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
