"""Contact stiffness of the fingers on an object: closed fingers driven straight down onto the rim
of ``sim/table_cup.yaml``'s cup at each speed given, with the safety monitor attached (the cup a
grasp target); prints the contact speed, the arm's effective mass along -z, the peak filtered and
raw wrist force, and with ``--trace`` the first steps of the contact (filtered/raw N, TCP mm/s).

    .venv/bin/python bench/bench_contact_stiffness.py [--max-force N] [--trace] [--onto rim|table] 0.01 0.05 0.15
"""

from __future__ import annotations

import argparse

import numpy as np
import pybullet as p

from _util import ROOT

from bt_manip.plant.panda import TCP_LINK
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.safety.limits import SafetySpec
from bt_manip.safety.monitor import SafetyMonitor
from bt_manip.safety.pfl import effective_mass_kg


def run(v: float, max_force_n: float, trace: bool, onto: str) -> None:
    with Plant(load_scene(ROOT / "sim" / "table_cup.yaml"), seed=0) as plant:
        arm, c = plant.arm, plant.client
        mon = SafetyMonitor(SafetySpec(max_force_n=max_force_n)).attach(plant)
        with mon.motion_scope("bench set-up"):
            mon.set_grasp_targets(["cup"])
            cup = np.array(p.getBasePositionAndOrientation(plant.objects["cup"].body, physicsClientId=c)[0])
            top = plant.table_top_z + 0.10
            _, orn = arm.tcp_pose()
            arm.set_gripper(0.0, 20.0)
            above = cup + np.array([-0.035, 0.0, 0.0])  # the TCP over the rim (radius 35 mm)
            if onto == "table":  # beside the cup, over the bare table top
                top = plant.table_top_z
                above = cup + np.array([-0.12, 0.0, 0.0])
            above[2] = top + 0.06
            m = arm.move_to(above, orn, 0.2)
            for _ in range(1500):
                plant.step()
                if m.at_end and np.linalg.norm(arm.tcp_velocity()) < 1e-3:
                    break
            plant.settle(0.3)
            plant.wrist.set_tare()
            joints = [j for j in range(p.getNumJoints(arm.body, physicsClientId=c))
                      if p.getJointInfo(arm.body, j, physicsClientId=c)[2] != p.JOINT_FIXED]
            q = [p.getJointState(arm.body, j, physicsClientId=c)[0] for j in joints]
            m_r = effective_mass_kg(arm.body, TCP_LINK, q, np.array([0.0, 0.0, -1.0]), c)
            down = above.copy()
            down[2] = top - 0.02
            arm.move_to(down, orn, v, accel_mps2=2.0)
            peak = peak_raw = v_contact = 0.0
            steps: list[str] = []
            at = 0
            for _ in range(int((0.12 / v + 0.5) / plant.dt)):
                speed = float(np.linalg.norm(arm.tcp_velocity()))
                plant.step()
                f = mon.force_n
                fr = float(np.linalg.norm(plant.wrist.raw[:3] - plant.wrist.tare[:3]))
                peak, peak_raw = max(peak, f), max(peak_raw, fr)
                if not steps and fr < 5.0:
                    v_contact = speed
                if fr >= 5.0 or steps:
                    steps.append(f"{f:.0f}/{fr:.0f}/{speed * 1000:.0f}{'c' if mon.compliant else ''}")
                if f >= peak and f > 0:
                    at = len(steps)
        print(f"v {v:.3f}  contact {v_contact:.3f} m/s  m_R {m_r:.2f} kg  peak filtered {peak:.1f} N  "
              f"raw {peak_raw:.1f} N  {mon.estop or 'no e-stop'}")
        if trace:
            print("    first:", " ".join(steps[:12]))
            print(f"    at the peak (step {at} of the contact):", " ".join(steps[max(0, at - 10):at + 3]))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("speeds", nargs="+", type=float)
    ap.add_argument("--max-force", type=float, default=50.0)
    ap.add_argument("--trace", action="store_true")
    ap.add_argument("--onto", choices=["rim", "table"], default="rim")
    a = ap.parse_args()
    for v in a.speeds:
        run(v, a.max_force, a.trace, a.onto)
