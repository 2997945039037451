"""(b) Real-time factor of pick_cup against raw pybullet stepping of the same scene (target >= 0.5x).

pick_cup: ``bt_manip.run_task`` with no recording; the real-time factor is sim time over the wall
time of the tick loop (the runner's ``wall_time_s``), and also over the whole call (plant built,
tree built, judged). Raw: the same scene built by the same :class:`~bt_manip.plant.plant.Plant`
(same bodies, same time step, same solver settings), then ``stepSimulation`` alone for the same
number of steps: no tree, no controller, no sensors, no safety monitor. Several seeds, each run
twice (the faster kept); medians over the seeds.
"""

from __future__ import annotations

import argparse
import statistics
import time

from _util import TASKS, env_int, machine, table, verdict

import pybullet as p

import bt_manip
from bt_manip.plant.plant import Plant
from bt_manip.runner import resolve_scene

TARGET = 0.5


def raw_stepping(scene, seed: int, steps: int) -> float:
    """Wall seconds of ``steps`` bare stepSimulation calls on the scene of this seed."""
    plant = Plant(scene, seed=seed)
    try:
        c = plant.client
        t0 = time.perf_counter()
        for _ in range(steps):
            p.stepSimulation(physicsClientId=c)
        return time.perf_counter() - t0
    finally:
        plant.close()


class Breakdown:
    """Observer that times the parts of the tick loop of one episode (the timers cost a little)."""

    def __init__(self):
        self.t: dict[str, float] = {}

    def _wrap(self, name, fn):
        t = self.t
        t.setdefault(name, 0.0)
        clock = time.perf_counter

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
        self.t0 = time.perf_counter()

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report) -> None:
        p.stepSimulation = self._orig_step
        self.total = time.perf_counter() - self.t0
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
    rows, ratios, ratios_all = [], [], []
    for seed in range(args.seeds):
        # Twice each, the faster kept: the machine is shared, and a slow outlier says nothing.
        best = None
        for _ in range(2):
            t0 = time.perf_counter()
            r = bt_manip.run_task(spec, seed=seed)
            call = time.perf_counter() - t0
            if best is None or r["wall_time_s"] < best[0]["wall_time_s"]:
                best = (r, call)
        rep, call_wall = best
        sim = rep["sim_time_s"]
        steps = int(round(sim / dt))
        raw_wall = min(raw_stepping(scene, seed, steps) for _ in range(2))
        rtf_loop, rtf_call, rtf_raw = sim / rep["wall_time_s"], sim / call_wall, sim / raw_wall
        ratios.append(rtf_loop / rtf_raw)
        ratios_all.append(rtf_call / rtf_raw)
        rows.append([seed, "ok" if rep["success"] else rep["failure"]["reason"], f"{sim:.2f}", steps,
                     f"{rtf_loop:.1f}x", f"{rtf_call:.1f}x", f"{rtf_raw:.1f}x", f"{ratios[-1]:.2f}x",
                     f"{1e6 * rep['wall_time_s'] / steps:.0f}", f"{1e6 * raw_wall / steps:.0f}"])
    print(table(["seed", "result", "sim s", "steps", "RTF loop", "RTF call", "RTF raw", "loop/raw",
                 "us/step loop", "us/step raw"], rows))
    med, med_all = statistics.median(ratios), statistics.median(ratios_all)
    print(f"median loop/raw {med:.2f}x, whole call/raw {med_all:.2f}x (target >= {TARGET}x): "
          f"{verdict(med >= TARGET)}")
    print(breakdown(spec, 0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
