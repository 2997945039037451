"""(b) Real-time factor of pick_cup against raw pybullet stepping of the same scene, in CPU time.

pick_cup: ``bt_manip.run_task`` with no recording; the real-time factor is sim time over the CPU
time (``time.process_time``) of the tick loop, and also over the whole call (plant built, tree
built, judged). Raw: the same scene built by the same :class:`~bt_manip.plant.plant.Plant`
(same bodies, same time step, same solver settings), then ``stepSimulation`` alone for the same
number of steps: no tree, no controller, no sensors, no safety monitor. Several seeds, each run
twice (the faster kept); medians over the seeds.

The idle scene is cheaper to step than the episode (nothing moves, nothing touches), so a second
raw figure replays the episode itself: every motor command the run sent (``setJointMotorControl*``
on the plant's client, recorded step by step) is sent again to a fresh plant of the same seed,
with ``stepSimulation`` between them as the run did, and nothing else. The replay is checked to end
with every object where the run left it (the same physics, bit for bit); its time is the cost of
the episode's physics alone.

A floor: the replay's time plus the render time of the camera frames the run took (pybullet's
renderer, its CPU time measured inside the run) is what a tick loop would cost with no code of its own at all:
no tree, no IK, no safety monitor, no point fit, no grasp planning. ``floor/raw`` is the best
``loop/raw`` any controller could reach on this scene and camera. The idle-stepping baseline has
no target: ``bench_loop.py`` compares the loop with the two references a user would (a plain
scripted pick on the same plant, and this floor), with their targets.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import pybullet as p
from _util import TASKS, env_int, machine, table
from bench_loop import CpuTimer, EpisodeRecorder

import bt_manip
from bt_manip.plant.plant import Plant
from bt_manip.runner import resolve_scene


def raw_stepping(scene, seed: int, steps: int) -> float:
    """Wall seconds of ``steps`` bare stepSimulation calls on the scene of this seed."""
    plant = Plant(scene, seed=seed)
    try:
        c = plant.client
        t0 = time.process_time()
        for _ in range(steps):
            p.stepSimulation(physicsClientId=c)
        return time.process_time() - t0
    finally:
        plant.close()


class CommandRecorder(EpisodeRecorder):
    """Observer that records the motor commands and physics steps of one episode, in order, and
    times each camera render in CPU (the recording itself is bench_loop's)."""

    NAMES = ("setJointMotorControlArray", "setJointMotorControl2", "stepSimulation")

    def on_start(self, run) -> None:
        self.render_ms: list[float] = []  # CPU ms of each getCameraImage of the run
        client, render_ms = run.plant.client, self.render_ms
        render = p.getCameraImage
        self._orig["getCameraImage"] = render

        def timed_render(*a, **k):
            t0 = time.process_time()
            try:
                return render(*a, **k)
            finally:
                if k.get("physicsClientId", 0) == client:
                    render_ms.append(1000.0 * (time.process_time() - t0))

        p.getCameraImage = timed_render
        super().on_start(run)


def replay(scene, seed: int, events: list[tuple]) -> tuple[float, dict]:
    """Wall seconds of sending the recorded commands and steps to a fresh plant of this seed, and
    where the objects are at the end."""
    plant = Plant(scene, seed=seed)
    try:
        c = plant.client
        calls = [(getattr(p, name), a, dict(k, physicsClientId=c)) for name, a, k in events]
        t0 = time.process_time()
        for fn, a, k in calls:
            fn(*a, **k)
        wall = time.process_time() - t0
        final = {n: plant.true_pose(n)[0].tolist() for n in plant.objects}
        return wall, final
    finally:
        plant.close()


class Breakdown:
    """Observer that times the parts of the tick loop of one episode (the timers cost a little)."""

    def __init__(self):
        self.t: dict[str, float] = {}

    def _wrap(self, name, fn):
        t = self.t
        t.setdefault(name, 0.0)
        clock = time.process_time

        def timed(*a, **k):
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                t[name] += clock() - t0

        return timed

    def on_start(self, run) -> None:
        plant = run.plant
        plant.arm.control = self._wrap("arm controller (IK, motors)", plant.arm.control)
        plant.wrist.update = self._wrap("wrist F/T sensor (read, filter)", plant.wrist.update)
        plant.step_hooks[:] = [self._wrap(f"step hook {type(h).__name__}", h) for h in plant.step_hooks]
        run.tree.tick = self._wrap("tree tick (skills, conditions)", run.tree.tick)
        self.leaves = {}
        for node in run.tree.root.iterate():
            if not node.children:  # leaves: their update() is inside the tree tick
                name = f"  of which {getattr(node, 'bt_kind', type(node).__name__)}"
                self.leaves[name] = None
                node.update = self._wrap(name, node.update)
                node.initialise = self._wrap(name, node.initialise)
        self._orig_step = p.stepSimulation
        p.stepSimulation = self._wrap("pybullet stepSimulation", p.stepSimulation)
        self.t0 = time.process_time()

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report) -> None:
        p.stepSimulation = self._orig_step
        self.total = time.process_time() - self.t0
        self.steps = run.plant.steps


def breakdown(spec, seed: int) -> str:
    b = Breakdown()
    bt_manip.run_task(spec, seed=seed, observers=[b])
    top = {k: v for k, v in b.t.items() if k not in b.leaves}
    rows = []
    for name, v in sorted(top.items(), key=lambda kv: -kv[1]):
        rows.append([name, f"{1e6 * v / b.steps:.1f}", f"{100 * v / b.total:.0f}%"])
        if name.startswith("tree tick"):
            for leaf, lv in sorted(((k, b.t[k]) for k in b.leaves), key=lambda kv: -kv[1]):
                rows.append([leaf, f"{1e6 * lv / b.steps:.1f}", f"{100 * lv / b.total:.0f}%"])
    rest = b.total - sum(top.values())
    rows.append(["other (plant.step loop, runner)", f"{1e6 * rest / b.steps:.1f}", f"{100 * rest / b.total:.0f}%"])
    rows.append(["total (instrumented)", f"{1e6 * b.total / b.steps:.1f}", "100%"])
    return table(["where the tick loop's time goes (seed %d)" % seed, "us/step", "share"], rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=str(TASKS / "pick_cup.yaml"))
    ap.add_argument("--seeds", type=int, default=env_int("BENCH_RTF_SEEDS", 5))
    args = ap.parse_args()
    spec = bt_manip.load_task(args.task)
    scene = resolve_scene(spec, None)
    dt = scene.spec.physics.time_step_s
    print(f"== (b) real-time factor: {spec.task} vs raw pybullet stepping of the same scene ==")
    print(f"machine: {machine()}")
    rows, ratios, ratios_all, ratios_replay, floors, same = [], [], [], [], [], True
    for seed in range(args.seeds):
        # Twice each, the faster kept: the machine is shared, and a slow outlier says nothing.
        best = None
        for _ in range(2):
            t0 = time.process_time()
            timer = CpuTimer()
            r = bt_manip.run_task(spec, seed=seed, observers=[timer])
            call = time.process_time() - t0
            if best is None or timer.cpu < best[2]:
                best = (r, call, timer.cpu)
        rep, call_wall, loop_cpu = best
        sim = rep["sim_time_s"]
        steps = int(round(sim / dt))
        raw_wall = min(raw_stepping(scene, seed, steps) for _ in range(2))
        rec = CommandRecorder()
        bt_manip.run_task(spec, seed=seed, observers=[rec])  # not timed: the recorder costs a little
        replays = [replay(scene, seed, rec.events) for _ in range(2)]
        replay_wall = min(w for w, _ in replays)
        drift = max(math.dist(rec.final[n], pos) for _, final in replays for n, pos in final.items())
        same = same and drift == 0.0
        floor_wall = replay_wall + sum(rec.render_ms) / 1000.0
        floors.append(raw_wall / floor_wall)
        rtf_loop, rtf_call, rtf_raw = sim / loop_cpu, sim / call_wall, sim / raw_wall
        ratios.append(rtf_loop / rtf_raw)
        ratios_all.append(rtf_call / rtf_raw)
        ratios_replay.append(rtf_loop * replay_wall / sim)
        rows.append([seed, "ok" if rep["success"] else rep["failure"]["reason"], f"{sim:.2f}", steps,
                     f"{rtf_loop:.1f}x", f"{rtf_call:.1f}x", f"{rtf_raw:.1f}x", f"{ratios[-1]:.2f}x",
                     f"{sim / replay_wall:.1f}x", f"{ratios_replay[-1]:.2f}x",
                     f"{len(rec.render_ms)}x{statistics.mean(rec.render_ms):.0f}" if rec.render_ms else "-",
                     f"{floors[-1]:.2f}x",
                     f"{1e6 * loop_cpu / steps:.0f}", f"{1e6 * raw_wall / steps:.0f}",
                     f"{1e6 * replay_wall / steps:.0f}"])
    print(table(["seed", "result", "sim s", "steps", "RTF loop", "RTF call", "RTF raw", "loop/raw",
                 "RTF replay", "loop/replay", "frames x ms", "floor/raw", "us/step loop", "us/step raw", "us/step replay"], rows))
    med, med_all = statistics.median(ratios), statistics.median(ratios_all)
    med_replay = statistics.median(ratios_replay)
    print(f"median loop/raw {med:.2f}x, whole call/raw {med_all:.2f}x (CPU time; no target: see bench_loop.py)")
    print(f"median loop/replay {med_replay:.2f}x (the episode's own physics as the baseline; every replay "
          f"ended with the objects where the run left them: {same})")
    print(f"median floor/raw {statistics.median(floors):.2f}x: the episode's physics (replayed) and its camera "
          f"frames alone, with no tree, controller, monitor or perception code; no loop can do better")
    print(breakdown(spec, 0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
