"""Run one episode: tick the tree on sim time, step the plant between ticks, judge and report.

Loop: ``tree.tick()`` then ``plant.step(substeps)`` until the root is not RUNNING or the task's
sim-time limit is reached. Observers (logs, traces) see every tick and the end of the run, however
it ends: success, failure, emergency stop, an exception in a skill or plugin, or Ctrl-C.

Exit codes: 0 the tree succeeded and every criterion holds; 1 the task failed; 2 invalid input
(raised as :class:`~bt_manip.errors.TaskError` before anything runs); 3 emergency stop.
"""

from __future__ import annotations

import json
import signal
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import py_trees
from py_trees.common import Status

from .builder import RunContext, build_tree, reason_of, setup_tree
from .errors import TaskError
from .plant.scene import LoadedScene, load_scene
from .spec.task import TaskSpec
from .views import final_tree_lines

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_ESTOP = 0, 1, 2, 3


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
) -> dict:
    """Run one episode and return its report (see :func:`make_report`); ``report["exit_code"]`` is set.

    ``scene`` runs the task on another scene file than its own; the task is checked against it
    first, as ``bt-run --scene`` does: a task that names objects the scene lacks (or criteria it
    cannot judge) raises :class:`TaskError` with the loader's messages before the plant is built.
    """
    from .plant.plant import Plant

    observers = list(observers or [])
    loaded = resolve_scene(task, scene)
    if scene is not None and loaded is not None:
        check_scene(task, loaded, str(scene))
    plant = Plant(loaded, seed=seed, gui=gui) if loaded is not None else None
    try:
        tree = build_tree(task)
        setup_tree(tree, plant)
        run = Run(task, seed, loaded, plant, tree, tree.bt_run)
        return _execute(run, observers)
    finally:
        if plant is not None:
            plant.close()


class _DeferredInterrupt:
    """Ctrl-C and SIGTERM end the run at the next tick boundary, so every tick that was counted is
    also logged completely. A second signal interrupts at once."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        if self.signal_name is not None:
            raise KeyboardInterrupt(signal.Signals(signum).name)
        self.signal_name = signal.Signals(signum).name

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for name in self.SIGNALS:
            sig = getattr(signal, name)
            self._previous[sig] = signal.signal(sig, self._handle)

    def uninstall(self) -> None:
        for sig, prev in self._previous.items():
            signal.signal(sig, prev)
        self._previous.clear()


def _execute(run: Run, observers: list[Observer]) -> dict:
    task, plant, tree = run.task, run.plant, run.tree
    tick_dt = 1.0 / task.tick_hz
    substeps = max(1, int(round(tick_dt / plant.dt))) if plant is not None else 0
    for ob in observers:
        ob.on_start(run)
    timed_out = False
    in_tick = False
    stop = _DeferredInterrupt()
    try:
        stop.install()
        while True:
            if stop.signal_name:
                raise KeyboardInterrupt(stop.signal_name)
            in_tick = True
            tree.tick()
            run.tick += 1
            in_tick = False
            for ob in observers:
                ob.on_tick(run)
            if tree.root.status != Status.RUNNING:
                break
            if run.sim_time + 1e-9 >= task.max_sim_time_s:
                timed_out = True
                tree.root.stop(Status.INVALID)
                break
            if plant is not None:
                plant.step(substeps)
            else:
                run.ctx.clock.advance(tick_dt)
        run.status = "TIMEOUT" if timed_out else tree.root.status.name
    except KeyboardInterrupt as exc:
        run.ended_in_tick = run.tick + 1 if in_tick else None
        run.status = "INTERRUPTED"
        name = str(exc)
        run.error = (f"interrupted ({name})" if name and name != "SIGINT"
                     else "interrupted by the user (Ctrl-C)")
    except Exception as exc:  # a skill or plugin raised: report it, keep the logs
        run.ended_in_tick = run.tick + 1 if in_tick else None
        node = _failing_node(exc)
        run.status = "ERROR"
        run.error_node = node
        where = f"{node}: " if node else ""
        run.error = f"{where}{type(exc).__name__}: {exc}"
        run.error_trace = traceback.format_exc()  # type: ignore[attr-defined]
    finally:
        stop.uninstall()
    report = make_report(run, timed_out)
    for ob in observers:
        try:
            ob.on_end(run, report)
        except Exception as exc:  # a broken observer must not hide the run's result
            report.setdefault("observer_errors", []).append(f"{type(ob).__name__}: {exc}")
    return report


def make_report(run: Run, timed_out: bool) -> dict:
    """The run report. Besides the outcome (``status``, ``success``, ``exit_code``, ``failure``,
    ``criteria``), ``ticks`` counts the ticks that completed, and ``ended_in_tick`` is the 1-based
    number of the tick under way when the run ended (status ERROR: a skill or plugin raised in it;
    INTERRUPTED: a second Ctrl-C), None when the run ended between ticks. A run whose first tick
    raised has ``ticks`` 0 and ``ended_in_tick`` 1. ``final_tree`` is the tree with each node's last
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
        "sim_time_s": round(run.sim_time, 4),
        "wall_time_s": round(time.perf_counter() - run.started_wall, 4),
        "safety": monitor.report() if monitor else {"estop": False, "events": [], "max_tcp_speed_mps": 0.0,
                                                    "peak_force_n": 0.0, "min_human_distance_m": None},
        "objects": _objects(plant),
        "final_tree": final_tree_lines(run.tree.root, run.error_node) if getattr(run, "tree", None) else [],
        "log": None,
    }


def write_report(report: dict, path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, default=str) + "\n", encoding="utf-8")


def ticks_text(report: dict) -> str:
    """``172 ticks``; for a run that ended inside a tick, the tick it ended in (``failed in tick 1``:
    the first tick raised), and for one that raised between ticks, how many had completed."""
    n, during = report["ticks"], report.get("ended_in_tick")
    what = {"ERROR": "failed", "INTERRUPTED": "interrupted"}.get(report["status"])
    if what and during is not None:
        return f"{what} in tick {during}"
    if what:
        return f"{what} after {n} tick{'' if n == 1 else 's'}"
    return f"{n} tick{'' if n == 1 else 's'}"
