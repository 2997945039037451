"""Helpers of the safety tests: task text, and probes that record what the monitor saw at every step."""

from __future__ import annotations

import numpy as np

PICK = """\
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp:    {object: "{cup}", output: "{grasps}"}
    - approach:      {grasp: "{grasps}", standoff_m: 0.10}
    - close_gripper: {max_force_n: 20}
    - lift:          {height_m: 0.15}
"""


def indent(text: str, n: int) -> str:
    return "".join(" " * n + line + "\n" for line in text.splitlines())


class StepProbe:
    """Runner observer that also hooks the plant: per physics step, what the monitor measured."""

    def __init__(self):
        self.rows: list[dict] = []
        self.plant = None
        self.final: dict = {}

    def on_start(self, run) -> None:
        self.plant = run.plant
        run.plant.step_hooks.append(self._step)  # after the monitor (it is first)

    def _step(self, plant) -> None:
        m = plant.safety
        self.rows.append({
            "t": plant.sim_time, "d": m.human_distance_m, "speed": m.tcp_speed_mps,
            "limit": m.speed_limit(m.human_distance_m), "toward": m.link_toward_speed_mps,
            "force": m.force_n, "compliant": m.compliant, "estop": m.estopped, "halted": plant.arm.halted,
            "offset": plant.arm.impedance.x.copy(), "tcp": plant.arm.tcp_pose()[0],
            "fingers": plant.arm.finger_forces(), "hold": m.handover_hold,
            "raw_z": float(plant.wrist.filtered[2] - plant.wrist.tare[2]),
            "F": m.external_force.copy(), "bystander_d": m.bystander_distance_m,
        })

    def on_tick(self, run) -> None:
        pass

    def on_end(self, run, report) -> None:
        w = run.plant.wrist
        self.final = {"raw_force_z": float(w.filtered[2] - w.tare[2]), "tcp": run.plant.arm.tcp_pose()[0]}

    def series(self, key: str) -> np.ndarray:
        return np.array([r[key] for r in self.rows])


def yield_along_push(probe: "StepProbe") -> np.ndarray:
    """The impedance offset that went farthest, checked to be > 5 cm and within ~45 deg of the mean
    push (the external force while compliant and above 10 N)."""
    off = probe.series("offset")
    push = np.mean([row["F"] for row in probe.rows if row["compliant"] and row["force"] > 10], axis=0)
    far = off[np.argmax(np.linalg.norm(off, axis=1))]
    assert np.linalg.norm(far) > 0.05
    assert np.dot(far, push) / (np.linalg.norm(far) * np.linalg.norm(push)) > 0.7
    return far
