"""The tick loop's cost against a plain scripted pick and against the floor, in CPU time.

For pick_cup, pick_and_place_cup and clear_table, on the same scene and seed:

* **loop**: ``bt_manip.run_task`` with no recording; the CPU time (``time.process_time``) of the
  tick loop, from the first tick to the report (the tree, skills, the controller's IK, the safety
  monitor and the wrist sensor at every physics step, the camera frames, fit and planning);
* **scripted**: what a user writes without bt_manip: the same plant (scene, seed, bodies, solver),
  then every physics step ``calculateInverseKinematics`` toward a waypoint, ``setJointMotorControlArray``
  and ``stepSimulation``, and nothing else (no tree, monitor, wrist filter, camera or planning).
  The waypoints come from the true poses: above each object the loop moved, down, close, up, over
  to where the loop left it, and down and open where the loop set it down;
* **floor**: the episode replayed (bench_rtf's): every motor command and physics step the loop
  sent, and every camera frame it rendered (``getCameraImage`` with the same arguments), sent
  again to a fresh plant of the same seed, and nothing else. The replay is checked to end with
  every object where the run left it.

Each figure is a real-time factor in CPU time (simulated seconds per CPU second); the ratios are
the loop's over the reference's (1.0x: as cheap per simulated second). The three are run
interleaved, ``--repeats`` times each, and the median kept, so that other work on the machine
moves all three alike. Targets: loop >= 0.6x of the scripted pick and >= 0.4x of the floor.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np
import pybullet as p
from _util import TASKS, env_int, machine, table, target_line

import bt_manip
from bt_manip.plant.geometry import quat_to_matrix, slerp, top_down_quat
from bt_manip.plant.panda import ARM_JOINTS, FINGER_JOINTS, FINGER_MAX_M, MAX_TORQUE_NM, TCP_LINK
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import BoxObject
from bt_manip.runner import resolve_scene

TARGET_SCRIPTED = 0.6
TARGET_FLOOR = 0.4
TASK_NAMES = ("pick_cup", "pick_and_place_cup", "clear_table")
CPU = time.process_time


class CpuTimer:
    """Observer: CPU seconds from the first tick to the end of the run."""

    def on_start(self, run) -> None:
        self.t0 = CPU()

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report) -> None:
        self.cpu = CPU() - self.t0
        self.steps = run.plant.steps


class EpisodeRecorder:
    """Observer that records, in order, the motor commands, physics steps and camera renders one
    episode sent to its plant (not timed: the recording costs a little)."""

    NAMES = ("setJointMotorControlArray", "setJointMotorControl2", "stepSimulation", "getCameraImage")

    def __init__(self):
        self.events: list[tuple] = []
        self._orig: dict = {}

    def on_start(self, run) -> None:
        client, events = run.plant.client, self.events
        for name in self.NAMES:
            fn = getattr(p, name)
            self._orig[name] = fn

            def recording(*a, _fn=fn, _name=name, **k):
                if k.get("physicsClientId", 0) == client:
                    events.append((_name, a, {key: (list(v) if isinstance(v, (list, tuple)) else v)
                                              for key, v in k.items() if key != "physicsClientId"}))
                return _fn(*a, **k)

            setattr(p, name, recording)

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report) -> None:
        for name, fn in self._orig.items():
            setattr(p, name, fn)
        self.final = {n: run.plant.true_pose(n)[0].tolist() for n in run.plant.objects}


def floor_cpu(scene, seed: int, events: list[tuple]) -> tuple[float, int, dict]:
    """CPU seconds of replaying ``events`` on a fresh plant of this seed; the physics steps; and
    where the objects end."""
    with Plant(scene, seed=seed) as plant:
        c = plant.client
        calls = [(getattr(p, name), a, dict(k, physicsClientId=c)) for name, a, k in events]
        t0 = CPU()
        for fn, a, k in calls:
            fn(*a, **k)
        cpu = CPU() - t0
        steps = sum(1 for name, _, _ in events if name == "stepSimulation")
        return cpu, steps, {n: plant.true_pose(n)[0].tolist() for n in plant.objects}


# -- the scripted pick ------------------------------------------------------------------------
SPEED_MPS = 0.25
GRIP_S = 0.6  # time to close or open the fingers (waiting, IK still sent every step)


def _closing_yaw(plant: Plant, name: str) -> float:
    """Close across a box's narrower side; any direction for a cylinder (as at home)."""
    o = plant.objects[name]
    if isinstance(o.spec, BoxObject):
        sx, sy = o.spec.size_m[0], o.spec.size_m[1]
        m = quat_to_matrix(plant.true_pose(name)[1])
        axis = m[:, 1] if sy < sx else m[:, 0]
        return math.atan2(axis[1], axis[0])
    return 0.0


def _height(spec) -> float:
    if hasattr(spec, "height_m"):
        return float(spec.height_m)
    return float(spec.size_m[2])


def scripted_waypoints(plant: Plant, moves: list[tuple[str, np.ndarray]]) -> list[tuple]:
    """(position, orientation, gripper width, seconds) segments: for each (object, where the loop
    left it): above it, down, close, up, over, (down, open, up when it was set down)."""
    home_pos, home_orn = plant.arm.tcp_pose()
    segs: list[tuple] = []
    pos, orn = home_pos, home_orn

    def go(to_pos, to_orn, width, seconds=None):
        nonlocal pos, orn
        dist = float(np.linalg.norm(np.asarray(to_pos) - pos))
        segs.append((pos, orn, np.asarray(to_pos, float), np.asarray(to_orn, float), width,
                     seconds if seconds is not None else max(0.2, dist / SPEED_MPS)))
        pos, orn = np.asarray(to_pos, float), np.asarray(to_orn, float)

    for name, final in moves:
        o = plant.objects[name]
        start = plant.true_pose(name)[0]
        h = _height(o.spec)
        grasp_z = start[2] + h / 2 - min(0.03, h / 3)
        q = top_down_quat(_closing_yaw(plant, name))
        grasp = np.array([start[0], start[1], grasp_z])
        above = grasp + [0, 0, 0.10]
        go(above, q, 2 * FINGER_MAX_M)
        go(grasp, q, 2 * FINGER_MAX_M)
        go(grasp, q, 0.0, GRIP_S)
        go(grasp + [0, 0, 0.12], q, 0.0)
        drop = np.array([final[0], final[1], final[2] + h / 2 - min(0.03, h / 3)])
        set_down = final[2] < start[2] + 0.03
        go(np.array([drop[0], drop[1], max(drop[2], grasp_z) + 0.12]), q, 0.0)
        if set_down:
            go(drop + [0, 0, 0.01], q, 0.0)
            go(drop + [0, 0, 0.01], q, 2 * FINGER_MAX_M, GRIP_S)
            go(drop + [0, 0, 0.12], q, 2 * FINGER_MAX_M)
    return segs


def scripted_cpu(scene, seed: int, moves: list[tuple[str, np.ndarray]]) -> tuple[float, int, dict]:
    """CPU seconds of the scripted pick on a fresh plant of this seed; its physics steps; and how
    high each moved object ended above where it started (m)."""
    with Plant(scene, seed=seed) as plant:
        c, robot, dt = plant.client, plant.robot, plant.dt
        segs = scripted_waypoints(plant, moves)
        forces = list(MAX_TORQUE_NM)
        z0 = {n: plant.true_pose(n)[0][2] for n, _ in moves}
        steps = 0
        t0 = CPU()
        width = None
        for p0, q0, p1, q1, w, seconds in segs:
            n = max(1, int(round(seconds / dt)))
            if w != width:
                p.setJointMotorControlArray(robot, list(FINGER_JOINTS), p.POSITION_CONTROL,
                                            targetPositions=[w / 2] * 2, forces=[20.0, 20.0], physicsClientId=c)
                width = w
            for i in range(1, n + 1):
                u = i / n
                target = p0 + u * (p1 - p0)
                orn = slerp(q0, q1, u)
                sol = p.calculateInverseKinematics(robot, TCP_LINK, target.tolist(), orn.tolist(),
                                                   physicsClientId=c)
                p.setJointMotorControlArray(robot, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=sol[:7],
                                            forces=forces, physicsClientId=c)
                p.stepSimulation(physicsClientId=c)
                steps += 1
        cpu = CPU() - t0
        rise = {n: float(plant.true_pose(n)[0][2] - z0[n]) for n, _ in moves}
        return cpu, steps, rise


# -- the bench --------------------------------------------------------------------------------
def measure(task_names, seeds: int, repeats: int) -> list[dict]:
    cases = []
    for name in task_names:
        spec = bt_manip.load_task(TASKS / f"{name}.yaml")
        scene = resolve_scene(spec, None)
        for seed in range(seeds):
            rec = EpisodeRecorder()
            rep = bt_manip.run_task(spec, seed=seed, observers=[rec])
            moves = [(n, np.array(o["position_m"])) for n, o in rep["objects"].items()
                     if math.dist(o["position_m"], o["initial_position_m"]) > 0.02]
            cases.append(dict(task=name, spec=spec, scene=scene, seed=seed, report=rep, rec=rec, moves=moves,
                              loop=[], scripted=[], floor=[], same=True))
    kinds = ("loop", "scripted", "floor")
    for r in range(repeats):
        for case in cases:
            for k in range(3):  # the order turns each round: none of the three always runs first
                kind = kinds[(k + r) % 3]
                if kind == "loop":
                    timer = CpuTimer()
                    rep = bt_manip.run_task(case["spec"], seed=case["seed"], observers=[timer])
                    assert rep["sim_time_s"] == case["report"]["sim_time_s"], "the loop is not deterministic"
                    case["loop"].append(timer.cpu)
                    case["loop_steps"] = timer.steps
                elif kind == "scripted":
                    cpu, steps, rise = scripted_cpu(case["scene"], case["seed"], case["moves"])
                    case["scripted"].append(cpu)
                    case["scripted_steps"], case["rise"] = steps, rise
                else:
                    cpu, steps, final = floor_cpu(case["scene"], case["seed"], case["rec"].events)
                    case["floor"].append(cpu)
                    case["floor_steps"] = steps
                    case["same"] = case["same"] and all(
                        math.dist(case["rec"].final[n], pos) == 0.0 for n, pos in final.items())
    return cases


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default=",".join(TASK_NAMES), help="comma-separated task names (tasks/NAME.yaml)")
    ap.add_argument("--seeds", type=int, default=env_int("BENCH_LOOP_SEEDS", 2))
    ap.add_argument("--repeats", type=int, default=env_int("BENCH_LOOP_REPEATS", 3))
    args = ap.parse_args()
    names = [t for t in args.tasks.split(",") if t]
    print(f"== loop: {', '.join(names)} vs a plain scripted pick and the floor (replayed physics and camera "
          f"frames), CPU time ==")
    print(f"machine: {machine()}; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"seeds 0-{args.seeds - 1}, each kind {args.repeats} times interleaved, median CPU time")
    cases = measure(names, args.seeds, args.repeats)
    rows, by_task = [], {}
    for c in cases:
        dt = c["scene"].spec.physics.time_step_s
        loop, scr, flo = (statistics.median(c[k]) for k in ("loop", "scripted", "floor"))
        rtf_loop = c["loop_steps"] * dt / loop
        rtf_scr = c["scripted_steps"] * dt / scr
        rtf_flo = c["floor_steps"] * dt / flo
        r_scr, r_flo = rtf_loop / rtf_scr, rtf_loop / rtf_flo
        by_task.setdefault(c["task"], []).append((r_scr, r_flo))
        rise = ", ".join(f"{n} {1000 * v:+.0f}" for n, v in c["rise"].items())
        result = "ok" if c["report"]["success"] else (c["report"]["failure"] or {}).get("reason")
        rows.append([c["task"], c["seed"], result, c["loop_steps"], f"{1e6 * loop / c['loop_steps']:.0f}",
                     c["scripted_steps"], f"{1e6 * scr / c['scripted_steps']:.0f}",
                     f"{1e6 * flo / c['floor_steps']:.0f}", f"{rtf_loop:.1f}x", f"{rtf_scr:.1f}x", f"{rtf_flo:.1f}x",
                     f"{r_scr:.2f}x", f"{r_flo:.2f}x", rise or "-", "yes" if c["same"] else "NO"])
    print(table(["task", "seed", "result", "steps", "loop us/step", "scripted steps", "scripted us/step",
                 "floor us/step", "RTF loop", "RTF scripted", "RTF floor", "loop/scripted", "loop/floor",
                 "scripted: object z mm", "replay exact"], rows))
    print("(RTF: simulated seconds per CPU second; scripted: how far each object the loop moved ended above "
          "its start after the scripted pick)")
    for task, ratios in by_task.items():
        ms = statistics.median(r for r, _ in ratios)
        mf = statistics.median(f for _, f in ratios)
        print(target_line(f"loop/scripted {task}", ms, ">=", TARGET_SCRIPTED, "x"))
        print(target_line(f"loop/floor {task}", mf, ">=", TARGET_FLOOR, "x"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
