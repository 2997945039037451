"""The safety layer's figures: plant reaction and stopping, monitor cost, and the scenario targets.

Prints, for the record (a benchmark, not a timed test):

(a) reaction time and stopping time/distance of the arm, measured on the plant (these feed the
    look-ahead and the ISO/TS 15066 separation distance);
(b) what speed & separation monitoring costs per physics step;
(c) ``sim/table_cup_human_approach.yaml``: speed-limit violations on any tick (from ``--trace``)
    and any physics step, and whether the task still succeeds after the person leaves, for the
    linear law and the ``iso_ts_15066`` mode;
(d) ``sim/table_cup_push.yaml``: peak filtered wrist force against 1.5 x max_force_n, the push met
    in a latched stop (pick_cup_recover) and during a handover hold (compliant and stiff presets);
(e) ``sim/table_cup_obstacle.yaml``: the e-stop and the contact pair it names;
(f) e-stops in ``BENCH_SAFETY_EPISODES`` (default 200) nominal randomised pick_cup episodes, with
    ``bt eval``.

``BENCH_SAFETY_SEEDS`` (default 5) sets the seeds of (c)-(e).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pybullet as p
from _util import ROOT, TASKS, check_line, env_int, machine, table, verdict

import bt_manip
from bt_manip.eval import default_workers, evaluate
from bt_manip.log.trace import TraceWriter, read_trace
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.runner import run_task
from bt_manip.safety.limits import SafetySpec
from bt_manip.safety.monitor import TOUCH_DISTANCE_M, VIOLATION_TOL_MPS, SafetyMonitor

SIM = ROOT / "sim"
PLUGIN = ROOT / "tests" / "safety_plugin.py"


# -- (a) ------------------------------------------------------------------------------------------
def measure_stopping() -> list[list]:
    """Cruise in a straight line, then drop the speed cap to 0 (protective stop) or halt (e-stop)."""
    rows = []
    for how in ("protective stop (cap 0)", "emergency stop (halt)"):
        for v in (0.1, 0.25, 0.5):
            with Plant(load_scene(SIM / "table_cup.yaml"), seed=0) as plant:
                arm = plant.arm
                pos, orn = arm.tcp_pose()
                arm.move_to(pos + np.array([0.0, -0.55, -0.05]), orn, v)
                speed = 0.0
                for _ in range(2000):
                    plant.step()
                    speed = float(np.linalg.norm(arm.tcp_velocity()))
                    if arm.motion.v >= v - 1e-9 and speed >= 0.97 * v:
                        break
                v0, p0, t0 = speed, arm.tcp_pose()[0], plant.sim_time
                if how.startswith("protective"):
                    arm.speed_cap_mps = 0.0
                else:
                    arm.halt()
                t_react = t_stop = None
                while plant.sim_time - t0 < 2.0:
                    plant.step()
                    s = float(np.linalg.norm(arm.tcp_velocity()))
                    if t_react is None and s < 0.95 * v0:
                        t_react = plant.sim_time - t0
                    if s < 0.005:
                        t_stop = plant.sim_time - t0
                        break
                dist = float(np.linalg.norm(arm.tcp_pose()[0] - p0))
                rows.append([how, f"{v0:.3f}", f"{t_react * 1000:.1f}", f"{t_stop:.3f}", f"{dist * 1000:.1f}",
                             f"{v0 / 2.0:.3f}" if how.startswith("protective") else "-"])
    return rows


# -- (b) ------------------------------------------------------------------------------------------
PERSON_NEAR = """\
scene: cost
objects:
  - {name: cup, category: cup, shape: cylinder, radius_m: 0.035, height_m: 0.10, mass_kg: 0.2,
     region: {x_m: [0.5, 0.55], y_m: [-0.05, 0.05]}}
humans:
  - {name: near, start_m: [0.5, -0.75]}
"""


def measure_cost(tmp: Path) -> list[list]:
    rows = []
    scene = tmp / "near.yaml"
    scene.write_text(PERSON_NEAR)
    with Plant(load_scene(scene), seed=0) as plant:
        for q in (0.5, 2.5, 3.0):
            hb = plant.human_body_ids[0]
            t = time.perf_counter()
            for _ in range(500):
                p.getClosestPoints(hb, plant.robot, q, physicsClientId=plant.client)
            rows.append([f"getClosestPoints(torso, robot, {q} m)", f"{(time.perf_counter() - t) / 500 * 1e6:.0f} us"])
    for label, path in (("plant.step(), no person, monitor attached", SIM / "table_cup.yaml"),
                        ("plant.step(), person at 0.5 m, no monitor", scene),
                        ("plant.step(), person at 0.5 m, monitor attached", scene)):
        with Plant(load_scene(path), seed=0) as plant:
            if "monitor attached" in label:
                SafetyMonitor(SafetySpec()).attach(plant)
            plant.step(50)
            t = time.perf_counter()
            plant.step(720)
            rows.append([label, f"{(time.perf_counter() - t) / 720 * 1e6:.0f} us"])
    return rows


# -- (c)-(e) --------------------------------------------------------------------------------------
def with_safety(tmp: Path, task: Path, extra: str, name: str) -> Path:
    text = task.read_text()
    assert "safety: {max_force_n: 40}" in text
    out = tmp / name
    out.write_text(text.replace("safety: {max_force_n: 40}", "safety: {max_force_n: 40, " + extra + "}")
                   .replace("../sim/", f"{SIM}/"))
    return out


def tick_violations(trace: list[dict]) -> int:
    """Ticks with the TCP faster than the limit, leaving out ticks where a person touches the robot
    (their push moves it; those are counted as contact ticks)."""
    return sum(1 for row in trace if row["tcp_speed_mps"] > row["speed_limit_mps"] + VIOLATION_TOL_MPS
               and not touching(row))


def touching(row: dict) -> bool:
    return row["human_distance_m"] is not None and row["human_distance_m"] <= TOUCH_DISTANCE_M


def human_runs(tmp: Path, seeds: list[int]) -> tuple[list[list], bool]:
    rows, ok_all = [], True
    tasks = [("linear", TASKS / "pick_cup.yaml"),
             ("iso_ts_15066", with_safety(tmp, TASKS / "pick_cup.yaml", "separation: iso_ts_15066", "iso.yaml"))]
    for mode, task in tasks:
        spec = bt_manip.load_task(task)
        for seed in seeds:
            trace_path = tmp / f"{mode}-{seed}.jsonl"
            r = run_task(spec, seed=seed, scene=SIM / "table_cup_human_approach.yaml", observers=[TraceWriter(trace_path)])
            tr = read_trace(trace_path)
            tick_viol = tick_violations(tr)
            s = r["safety"]
            ok = r["exit_code"] == 0 and tick_viol == 0 and s["speed_violation_steps"] == 0 \
                and s["link_speed_violation_steps"] == 0
            ok_all &= ok
            rows.append([mode, seed, r["exit_code"], len(tr), tick_viol, s["speed_violation_steps"],
                         s["link_speed_violation_steps"], f"{s['min_human_distance_m']:.3f}",
                         f"{s['protective_stop_time_s']:.2f}", f"{r['sim_time_s']:.2f}", verdict(ok)])
    return rows, ok_all


def push_runs(tmp: Path, seeds: list[int]) -> tuple[list[list], bool]:
    rows, ok_all = [], True
    recover = bt_manip.load_task(TASKS / "pick_cup_recover.yaml")
    for seed in seeds:
        trace_path = tmp / f"push-{seed}.jsonl"
        r = run_task(recover, seed=seed, scene=SIM / "table_cup_push.yaml", observers=[TraceWriter(trace_path)])
        tr = read_trace(trace_path)
        s = r["safety"]
        causes = ",".join(e["cause"] for e in s["events"] if e["kind"] == "estop")
        comp = sum(1 for e in s["events"] if e["kind"] == "compliance")
        viol = tick_violations(tr)
        ok = s["peak_force_n"] <= 60.0 and viol == 0 and r["exit_code"] == 0
        ok_all &= ok
        rows.append(["pick_cup_recover (latched stop, then reset)", seed, r["exit_code"], f"{s['peak_force_n']:.1f}",
                     "60.0", causes or "-", comp, s["estop_resets"], viol, sum(map(touching, tr)), verdict(ok)])
    for preset in ("compliant", "stiff"):
        hold = tmp / f"hold-{preset}.yaml"
        hold.write_text(textwrap.dedent(f"""\
            task: hold_{preset}
            scene: {SIM}/table_cup.yaml
            plugins: [{PLUGIN}]
            safety: {{max_force_n: 40, impedance: {preset}}}
            tree:
              hold_for_handover: {{duration_s: 9, partner: pusher}}
            """))
        spec = bt_manip.load_task(hold)
        for seed in seeds:
            trace_path = tmp / f"hold-{preset}-{seed}.jsonl"
            r = run_task(spec, seed=seed, scene=SIM / "table_cup_push.yaml", observers=[TraceWriter(trace_path)])
            tr = read_trace(trace_path)
            s = r["safety"]
            causes = ",".join(e["cause"] for e in s["events"] if e["kind"] == "estop")
            comp = sum(1 for e in s["events"] if e["kind"] == "compliance")
            viol = tick_violations(tr)
            ok = s["peak_force_n"] <= 60.0 and viol == 0
            if preset == "compliant":
                ok_all &= ok
            rows.append([f"handover hold, {preset}", seed, r["exit_code"], f"{s['peak_force_n']:.1f}", "60.0",
                         causes or "-", comp, s["estop_resets"], viol, sum(map(touching, tr)),
                         verdict(ok) if preset == "compliant" else "(contrast)"])
    return rows, ok_all


def obstacle_runs(seeds: list[int]) -> tuple[list[list], bool]:
    rows, ok_all = [], True
    spec = bt_manip.load_task(TASKS / "pick_cup.yaml")
    for seed in seeds:
        r = run_task(spec, seed=seed, scene=SIM / "table_cup_obstacle.yaml")
        ev = next((e for e in r["safety"]["events"] if e["kind"] == "estop"), None)
        ok = r["exit_code"] == 3 and ev is not None and ev["cause"] == "collision" and "touched bar" in ev["detail"]
        ok_all &= ok
        rows.append([seed, r["exit_code"], ev["cause"] if ev else "-", (ev["detail"] if ev else "-")[:70],
                     f"{ev['sim_time_s']:.3f}" if ev else "-", verdict(ok)])
    return rows, ok_all


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=env_int("BENCH_SAFETY_EPISODES", 200))
    ap.add_argument("--seeds", type=int, default=env_int("BENCH_SAFETY_SEEDS", 5))
    ap.add_argument("--workers", type=int, default=default_workers())
    args = ap.parse_args()
    seeds = list(range(args.seeds))
    print("== safety: plant stopping, monitor cost, scenario targets ==")
    print(f"machine: {machine()}")
    results = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print("\n(a) stopping on the plant (TCP speed from getLinkState; reaction = speed below 95 %; "
              "stopped = below 5 mm/s)")
        print(table(["stop", "from m/s", "reaction ms", "stop time s", "distance mm", "v/2.0 m/s^2 s"],
                    measure_stopping()))
        print("\n(b) cost per call / per physics step")
        print(table(["what", "time"], measure_cost(tmp)))
        print(f"\n(c) human approach scene, pick_cup, seeds {seeds[0]}-{seeds[-1]}: violations = TCP faster "
              f"than the limit by > {VIOLATION_TOL_MPS} m/s")
        rows, results["human"] = human_runs(tmp, seeds)
        print(table(["mode", "seed", "exit", "ticks", "tick viol.", "step viol.", "link viol.", "min d m",
                     "stopped s", "sim s", "target"], rows))
        print("\n(d) push scene: peak filtered wrist force (held object's weight removed) vs 1.5 x 40 N")
        rows, results["push"] = push_runs(tmp, seeds)
        print(table(["run", "seed", "exit", "peak N", "limit N", "e-stop cause", "compliance", "resets",
                     "tick viol.", "contact ticks", "target"], rows))
        print("\n(e) obstacle scene, pick_cup")
        rows, results["obstacle"] = obstacle_runs(seeds)
        print(table(["seed", "exit", "cause", "event detail", "t s", "target"], rows))
    print(f"\n(f) {args.episodes} nominal randomised episodes of pick_cup (bt eval, {args.workers} workers)")
    t = time.perf_counter()
    rep = evaluate(TASKS / "pick_cup.yaml", args.episodes, workers=args.workers)
    results["nominal"] = rep["estops"] == 0
    print(table(["episodes", "successes", "rate", "Wilson 95%", "e-stops", "failures by reason", "wall s"],
                [[rep["episodes"], rep["successes"], f"{100 * rep['success_rate']:.1f}%",
                  f"[{100 * rep['wilson95'][0]:.1f}%, {100 * rep['wilson95'][1]:.1f}%]", rep["estops"],
                  ", ".join(f"{k} {v}" for k, v in rep["failures_by_reason"].items()) or "-",
                  f"{time.perf_counter() - t:.0f}"]]))
    what = {"human": "human approach: no speed violation, task succeeds", "push": "push: peak force <= 1.5 x limit",
            "obstacle": "obstacle: e-stop names the contact", "nominal": "nominal pick_cup episodes: no e-stop"}
    print()
    for k, v in results.items():
        print(check_line(f"safety {what.get(k, k)}", v))
    return 0 if all(results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
