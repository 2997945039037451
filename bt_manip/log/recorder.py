"""A rerun recording of a run: why the tree did what it did, with the physics on the same timeline.

Use it as a runner observer::

    rec = RerunRecorder("runs/pick_cup/x.rrd")            # keep the file whatever happens
    rec = RerunRecorder(path, keep="failures")            # delete it again if the run succeeded
    rec = RerunRecorder.for_mode("failures", path)        # None for "none" (then record nothing)
    report = run_task(spec, seed=3, observers=[rec])
    report["log"]                                          # the path, or None when discarded
    rec.kept                                               # True / False once the run ended

``keep`` decides at the end of the run: ``"all"`` keeps every recording, ``"failures"`` keeps it
only when ``report["success"]`` is false (any failure, e-stop, exception, interruption, criteria
not met). ``bt eval --record failures|all|none`` maps directly onto :meth:`RerunRecorder.for_mode`.

What is in the file (timelines ``tick`` and ``sim_time``; the default blueprint lays it out):

* ``tree``, ``status/*``, ``log/tree``: the tree graph coloured by status, a status lane per node,
  status transitions with feedback (see :mod:`bt_manip.log.tree_log`).
* ``world/*``: the robot from its URDF with meshes, the table, objects, people and any other body,
  moving per tick (:mod:`bt_manip.log.scene3d`); the TCP path ``world/tcp/path``, the TCP
  ``world/tcp/now`` and the goal of the current move ``world/tcp/goal``; grasp candidates, the chosen
  grasp, place targets and the targets a task gives (:mod:`bt_manip.log.markers`).
* ``signals/force/{wrist_n,grip_n,limit_n,estop_n}``: the external wrist force the safety monitor
  checks (filtered, held object's weight removed; its peak over the physics steps of the tick), the
  grip force, the compliance and e-stop force limits; ``signals/speed/{tcp_mps,limit_mps,cap_mps,
  scale}``: TCP speed, the limit of the separation law, the cap the monitor commands and its ratio
  to the task's speed limit; ``signals/human/distance_m``: distance to the nearest person (its
  minimum over the tick's steps), when someone is in range; ``safety/mode``: a state lane
  (normal, hold, compliant, protective_stop, estop).
* ``world/camera`` and ``world/camera/{rgb,depth,segmentation}``: the camera's pose, pinhole and
  images whenever a skill rendered a frame (:mod:`bt_manip.log.camera_log`).
* ``log/events``: safety events (``plant.safety.events``) and node failures (``run.ctx.failures``)
  with their reasons, exceptions with their node, and the run's outcome as the last line.

Nothing lost: the file is rerun's streaming file sink, written as the run goes; per-tick values are
sent and written to the file every ``flush_every`` ticks, and :meth:`on_end` (which the runner
calls after success, failure, e-stop, an exception in a skill or plugin, a time limit, and
SIGINT/SIGTERM) sends the rest and closes the file. A process killed outright (SIGKILL) leaves the
file without its footer, readable up to the last flush (:mod:`bt_manip.log.rrd`). When the file
cannot be written (a full disk), the recorder stops writing, cuts any partial message off the end
(the file stays readable up to its last complete message) and says so in the report's
``observer_errors``: the run then exits 4.
"""

from __future__ import annotations

import math
import os
import uuid
from pathlib import Path

import numpy as np
import rerun as rr

from .blueprint import default_blueprint
from .camera_log import CameraLogger
from .columns import ColumnBatch
from .markers import MarkerLogger
from .rrd import rrd_status, truncate_to_complete
from .scene3d import SceneLogger
from .signals import deferred_signals
from .summary import ticks_text
from .tree_log import TreeLogger, layout_bounds, tree_layout, walk

RECORD_MODES = ("failures", "all", "none")
_EVENT_LEVEL = {"estop": "ERROR", "protective_stop": "WARN"}


def _write_error(path: Path, exc: BaseException) -> str:
    """Why rerun's file writer stopped, in words: its own error says only that it stopped."""
    try:
        st = os.statvfs(path.parent)
        if st.f_bavail * st.f_frsize < 1024 * 1024:
            return f"No space left on device ({path.parent} is full)"
    except OSError:
        pass
    return f"rerun could not write the file: {exc}"


class _StepPeaks:
    """Plant step hook: the peak wrist force and the closest person over the steps of one tick.

    The force is the safety monitor's external force (filtered, the held object's weight removed:
    what the force limits are checked against), or the tared sensor force without a monitor.
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.force_n = 0.0
        self.distance_m = math.inf

    def __call__(self, plant) -> None:
        mon = plant.safety
        f = mon.force_n if mon is not None and hasattr(mon, "force_n") else plant.wrist.force_n
        if f > self.force_n:
            self.force_n = f
        d = getattr(mon, "human_distance_m", None) if mon is not None else None
        if d is not None and d < self.distance_m:
            self.distance_m = d


def safety_mode(mon) -> str:
    """'estop', 'protective_stop', 'compliant', 'hold' (handover) or 'normal'."""
    if mon.estopped:
        return "estop"
    if getattr(mon, "protective_stop", False):
        return "protective_stop"
    if getattr(mon, "compliant", False):
        return "compliant"
    if getattr(mon, "handover_hold", False):
        return "hold"
    return "normal"


SAFETY_MODES = {"normal": (60, 180, 75, 255), "hold": (80, 150, 230, 255), "compliant": (240, 180, 40, 255),
                "protective_stop": (240, 120, 30, 255), "estop": (220, 50, 50, 255)}


class RerunRecorder:
    """Runner observer that writes one run to ``path`` (an ``.rrd`` file). See the module doc."""

    def __init__(self, path: str | Path, *, keep: str = "all", flush_every: int = 60,
                 full_meshes: bool = False):
        if keep not in ("all", "failures"):
            raise ValueError(f"keep must be 'all' or 'failures' (got {keep!r})")
        self.path = Path(path)
        self.keep = keep
        self.flush_every = max(1, int(flush_every))
        self.full_meshes = full_meshes
        self.rec: rr.RecordingStream | None = None
        #: None while running; True when the file was kept, False when it was discarded.
        self.kept: bool | None = None
        #: Why the file could not be written (then it is incomplete), or None.
        self.error: str | None = None

    @classmethod
    def for_mode(cls, mode: str, path: str | Path, **kwargs) -> "RerunRecorder | None":
        """The recorder for ``bt eval --record MODE``: 'all', 'failures', or None for 'none'."""
        if mode not in RECORD_MODES:
            raise ValueError(f"record mode must be one of {', '.join(RECORD_MODES)} (got {mode!r})")
        if mode == "none":
            return None
        return cls(path, keep=mode, **kwargs)

    # -- observer protocol -------------------------------------------------------------------
    def on_start(self, run) -> None:
        with deferred_signals():
            self._start(run)

    def on_tick(self, run) -> None:
        if self.error is not None:  # the file cannot be written: the rest of the run is not recorded
            return
        with deferred_signals():
            self._tick(run)

    def on_end(self, run, report: dict) -> None:
        with deferred_signals():  # a second Ctrl-C waits until the file is closed
            self._end(run, report)

    # -- parts -------------------------------------------------------------------------------
    def _start(self, run) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        plant = run.plant
        self.rec = rec = rr.RecordingStream(
            "bt_manip", recording_id=f"{run.task.task}-seed{run.seed}-{uuid.uuid4().hex[:8]}")
        rec.set_log_time_enabled(False)  # only the run's own timelines: tick and sim_time
        self.camera = CameraLogger(rec, plant) if plant is not None else None
        has_camera = self.camera is not None and self.camera.available
        bounds = layout_bounds(tree_layout(walk(run.tree.root)))
        rec.save(self.path, default_blueprint=default_blueprint(has_camera=has_camera, tree_bounds=bounds))
        if has_camera:
            self.camera.attach()
        rec.send_recording_name(f"{run.task.task} seed {run.seed}")
        rec.send_property("run", rr.AnyValues(task=run.task.task, seed=run.seed, file=str(run.task.file or ""),
                                              scene=str(run.scene.path) if run.scene else ""))
        self.batch = ColumnBatch(rec)
        self.tree = TreeLogger(rec, run.tree.root)
        self.markers = MarkerLogger(rec, run.ctx.namespace, [n for _, n, _, _ in self.tree.nodes],
                                    table_z=getattr(plant, "table_top_z", None))
        self.n_failures = 0
        self.n_events = 0
        self.ticks_since_flush = 0
        self.last_tick = 0
        self.last_tcp = None
        self.last_goal = None
        self.last_mode = None
        self.scene = None
        self.peaks = None
        if plant is not None:
            self.scene = SceneLogger(rec, plant, self.batch, full_meshes=self.full_meshes)
            self.peaks = _StepPeaks()
            plant.step_hooks.append(self.peaks)
            self._style_series()
        self._set_time(0, float(run.sim_time))
        rec.log("log/events", rr.TextLog(f"start: task {run.task.task}, seed {run.seed}", level="INFO"))

    def _tick(self, run) -> None:
        tick, t = run.tick, float(run.sim_time)
        self.last_tick = tick
        self._set_time(tick, t)
        self.tree.tick(tick, t)
        self.markers.tick()
        self._events(run, tick)
        plant = run.plant
        if plant is not None:
            self._signals(plant, tick, t)
            self.scene.tick(tick, t)
        if self.camera is not None:
            self.camera.tick = tick + 1  # frames rendered from now on belong to the next tick
        self.ticks_since_flush += 1
        if self.ticks_since_flush >= self.flush_every:
            self.batch.flush()
            self.ticks_since_flush = 0
            self._flush_file()

    def _flush_file(self) -> bool:
        """Wait until what was sent is in the file; a write error (a full disk) stops the recording."""
        try:
            self.rec.flush(timeout_sec=30.0)
            return True
        except RuntimeError as exc:  # rerun's file writer stopped ("File-writer thread shut down prematurely")
            self.error = _write_error(self.path, exc)
            return False

    def _end(self, run, report: dict) -> None:
        rec = self.rec
        if rec is None:
            return
        try:
            if self.error is None:
                self._finish(run, report)
        finally:
            try:
                if self.error is None:
                    self.batch.flush()
                    self._flush_file()
            finally:
                self._close(run, report)

    def _close(self, run, report: dict) -> None:
        rec = self.rec
        try:
            rec.disconnect()
        except RuntimeError as exc:
            self.error = self.error or _write_error(self.path, exc)
        try:
            complete, _ = rrd_status(self.path)
        except OSError as exc:
            complete = False
            self.error = self.error or (exc.strerror or str(exc))
        if not complete:
            try:
                kept = truncate_to_complete(self.path)
            except OSError:
                kept = None
            why = self.error or "the file was not closed properly"
            report.setdefault("observer_errors", []).append(
                f"recording {self.path}: incomplete ({why}); "
                + (f"readable up to its last complete message ({kept} bytes)" if kept is not None else "unreadable"))
        if self.peaks is not None and run.plant is not None and self.peaks in run.plant.step_hooks:
            run.plant.step_hooks.remove(self.peaks)
        if self.camera is not None:
            self.camera.detach()
        self.rec = None
        self.kept = self.keep == "all" or not report.get("success", False) or not complete
        if self.kept:
            report["log"] = str(self.path)
        else:
            try:
                os.remove(self.path)
            except FileNotFoundError:
                pass
            report["log"] = None

    def _set_time(self, tick: int, t: float) -> None:
        self.rec.set_time("tick", sequence=tick)
        self.rec.set_time("sim_time", duration=t)

    def _finish(self, run, report: dict) -> None:
        rec = self.rec
        if run.tick > self.last_tick:  # interrupted between the tick and this recorder's turn
            self._tick(run)
        # A run that ended inside a tick (an exception, Ctrl-C) ended during tick ``run.tick + 1``.
        mid_tick = run.status in ("ERROR", "INTERRUPTED") or getattr(run, "ended_in_tick", None) is not None
        tick = run.tick + 1 if mid_tick else run.tick
        t = float(run.sim_time)
        self._set_time(tick, t)
        node = getattr(run, "error_node", None)
        if run.status in ("ERROR", "TIMEOUT") and node:
            self.tree.exception_nodes.add(node)
        self.tree.tick(tick, t, force=mid_tick)
        self.markers.tick()
        self._events(run, tick)
        if run.error:
            rec.log("log/events", rr.TextLog(f"{run.status}: {run.error}", level="ERROR"))
            trace = getattr(run, "error_trace", None)
            if trace:
                rec.log("log/traceback", rr.TextDocument(trace, media_type="text/plain"))
        fail = report.get("failure")
        verdict = "SUCCESS" if report.get("success") else "FAILED"
        summary = (f"{verdict}: tree {report['status']}, exit {report['exit_code']}, {ticks_text(report)}, "
                   f"{report['sim_time_s']:.2f} s sim")
        if fail:
            summary += f"; failure: {fail.get('node')}: {fail.get('reason')}: {fail.get('message')}"
        for c in report.get("criteria", []):
            summary += f"; criterion {c['name']} {'ok' if c['ok'] else 'FAILED'}"
        rec.log("log/events", rr.TextLog(summary, level="ERROR" if fail else "INFO"))

    def _events(self, run, tick: int) -> None:
        """Safety events (the causes) first, then node failures, each at its own sim time."""
        rec = self.rec
        mon = getattr(run.plant, "safety", None) if run.plant is not None else None
        if mon is not None:
            for ev in mon.events[self.n_events:]:
                rec.set_time("sim_time", duration=float(getattr(ev, "sim_time_s", run.sim_time)))
                kind = getattr(ev, "kind", "event")
                rec.log("log/events", rr.TextLog(f"SAFETY {ev}", level=_EVENT_LEVEL.get(kind, "INFO")))
            self.n_events = len(mon.events)
        failures = run.ctx.failures
        for f in failures[self.n_failures:]:
            rec.set_time("sim_time", duration=float(f.sim_time_s))
            rec.log("log/events", rr.TextLog(f"FAILURE {f.node} ({f.kind}): {f.reason}: {f.message}",
                                             level="WARN"))
        self.n_failures = len(failures)
        rec.set_time("sim_time", duration=float(run.sim_time))

    def _style_series(self) -> None:
        rec = self.rec
        styles = {
            "signals/force/wrist_n": ("wrist force (peak per tick)", (30, 110, 220)),
            "signals/force/grip_n": ("grip force", (40, 170, 90)),
            "signals/force/limit_n": ("compliance limit", (240, 160, 30)),
            "signals/force/estop_n": ("e-stop limit", (220, 40, 40)),
            "signals/speed/tcp_mps": ("TCP speed", (30, 110, 220)),
            "signals/speed/limit_mps": ("speed limit (separation law)", (220, 40, 40)),
            "signals/speed/cap_mps": ("commanded speed cap", (240, 160, 30)),
            "signals/speed/scale": ("speed scale (cap / task limit)", (140, 90, 200)),
            "signals/human/distance_m": ("distance to person", (30, 110, 220)),
        }
        rec.log("safety/mode", rr.StateConfiguration(values=list(SAFETY_MODES), colors=list(SAFETY_MODES.values())),
                static=True)
        for ent, (name, color) in styles.items():
            rec.log(ent, rr.SeriesLines(names=[name], colors=[color], widths=[1.5]), static=True)
        rec.log("world/tcp/path", rr.LineStrips3D.from_fields(radii=[0.002], colors=[(255, 120, 0, 255)]),
                static=True)
        rec.log("world/tcp/now", rr.Points3D.from_fields(radii=[0.008], colors=[(255, 120, 0, 255)],
                                                         labels=["TCP"]), static=True)
        rec.log("world/tcp/goal", rr.Points3D.from_fields(radii=[0.008], colors=[(40, 120, 255, 255)],
                                                          labels=["move goal"]), static=True)

    def _signals(self, plant, tick: int, t: float) -> None:
        b = self.batch
        arm = plant.arm
        mon = plant.safety
        peaks = self.peaks
        b.scalar("signals/force/wrist_n", tick, t, peaks.force_n if peaks.force_n > 0 else
                 (mon.force_n if mon is not None else plant.wrist.force_n))
        if mon is not None and hasattr(mon, "held_body"):  # the monitor found the held body this step
            grip = max(0.0, min(arm.finger_forces())) if mon.held_body is not None else 0.0
            speed = float(mon.tcp_speed_mps)
        else:
            grip = plant.grip_force_n()
            speed = float(np.linalg.norm(arm.tcp_velocity()))
        b.scalar("signals/force/grip_n", tick, t, grip)
        pos, _ = arm.tcp_pose()
        b.scalar("signals/speed/tcp_mps", tick, t, speed)
        b.scalar("signals/speed/cap_mps", tick, t, float(arm.speed_cap_mps))
        if mon is not None:
            lim = mon.limits
            b.scalar("signals/force/limit_n", tick, t, float(getattr(lim, "compliance_force_n", lim.max_force_n)))
            estop_n = getattr(lim, "estop_force_n", None)
            if estop_n is not None:
                b.scalar("signals/force/estop_n", tick, t, float(estop_n))
            b.scalar("signals/speed/limit_mps", tick, t, float(getattr(mon, "speed_limit_mps", arm.speed_cap_mps)))
            if lim.max_tcp_speed_mps > 0:
                b.scalar("signals/speed/scale", tick, t, float(arm.speed_cap_mps) / float(lim.max_tcp_speed_mps))
            d = peaks.distance_m
            if not math.isfinite(d):
                d = getattr(mon, "human_distance_m", None)
            if d is not None:
                b.scalar("signals/human/distance_m", tick, t, float(d))
            mode = safety_mode(mon)
            if mode != self.last_mode:
                self.rec.log("safety/mode", rr.StateChange(state=[mode]))
                self.last_mode = mode
        peaks.reset()
        if self.last_tcp is not None:
            b.segment("world/tcp/path", tick, t, self.last_tcp, pos)
        b.point("world/tcp/now", tick, t, pos)
        self.last_tcp = pos
        m = arm.motion
        goal = None if m is None else tuple(float(v) for v in m.goal_pos)
        if goal is not None and goal != self.last_goal:
            b.point("world/tcp/goal", tick, t, goal)
        self.last_goal = goal
