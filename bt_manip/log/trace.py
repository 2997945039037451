"""``--trace out.jsonl``: one JSON object per tick with the numbers the safety layer works on.

Fields of every line (units in the names; ``null`` where there is nothing to measure):

* ``t`` sim time (s), ``tick`` (from 1);
* ``tcp`` [x, y, z] (m, world), ``tcp_speed_mps``;
* ``speed_limit_mps``: the TCP speed limit in force (the separation law at ``human_distance_m``;
  while the arm yields to a push, the yield speed cap), ``speed_cap_mps``: what the arm is
  commanded with (the limit with look-ahead and margin), ``link_toward_speed_mps``: the fastest
  robot point moving toward a person;
* ``human_distance_m``: nearest person to the robot or what it carries (null when nobody is within
  the sensing range);
* ``wrist_force_n``: filtered external wrist force, held object's weight removed; ``grip_force_n``;
* ``estop`` (bool), ``protective_stop`` (bool), ``compliant`` (bool);
* ``node``: the path of the active leaf (the tree's tip), or null.

A line is written and flushed per tick, so the file is complete up to the last tick however the
run ends.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


def _r(v: float | None, nd: int = 5) -> float | None:
    return None if v is None else round(float(v), nd)


class TraceWriter:
    """Runner observer that writes ``path`` (JSON lines).

    When a line cannot be written (a full disk) the trace stops there: a partial last line is cut
    off, so the file holds the complete lines of the ticks before, and the report's
    ``observer_errors`` says so (the run exits 4)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.file = None
        self.lines = 0
        self.error: str | None = None
        self.good_bytes = 0

    def on_start(self, run) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = self.path.open("w", encoding="utf-8")

    def row(self, run) -> dict:
        plant = run.plant
        tip = run.tree.tip()
        node = getattr(tip, "bt_path", tip.name) if tip is not None else None
        row = {"t": _r(run.sim_time, 6), "tick": run.tick, "tcp": None, "tcp_speed_mps": None,
               "speed_limit_mps": None, "speed_cap_mps": None, "link_toward_speed_mps": None,
               "human_distance_m": None, "wrist_force_n": None, "grip_force_n": None, "estop": False,
               "protective_stop": False, "compliant": False, "node": node}
        if plant is None:
            return row
        pos, _ = plant.arm.tcp_pose()
        m = plant.safety
        row.update(tcp=[_r(v) for v in pos], grip_force_n=_r(plant.grip_force_n(), 4))
        if m is None:
            return row
        row.update(
            tcp_speed_mps=_r(m.tcp_speed_mps), speed_limit_mps=_r(m.speed_limit_mps),
            speed_cap_mps=_r(m.commanded_cap_mps), link_toward_speed_mps=_r(m.link_toward_speed_mps),
            human_distance_m=_r(m.human_distance_m), wrist_force_n=_r(m.force_n, 4),
            estop=m.estopped, protective_stop=m.protective_stop, compliant=m.compliant,
        )
        return row

    def on_tick(self, run) -> None:
        if self.file is None or self.error is not None:
            return
        line = json.dumps(self.row(run)) + "\n"
        try:
            self.file.write(line)
            self.file.flush()
        except OSError as exc:
            self._fail(exc)
            return
        self.lines += 1
        self.good_bytes += len(line.encode("utf-8"))

    def _fail(self, exc: OSError) -> None:
        self.error = exc.strerror or str(exc)
        try:
            self.file.close()
        except OSError:
            pass
        self.file = None
        try:
            os.truncate(self.path, self.good_bytes)  # drop a partial last line
        except OSError:
            pass

    def on_end(self, run, report: dict) -> None:
        if self.file is not None:
            try:
                self.file.close()
            except OSError as exc:
                self.file = None
                self._fail(exc)
            self.file = None
        report["trace"] = str(self.path)
        if self.error is not None:
            report.setdefault("observer_errors", []).append(
                f"trace {self.path}: incomplete ({self.error}); it holds the first {self.lines} ticks")


def read_trace(path: str | Path) -> list[dict]:
    """The rows of a trace file (a last line without its newline, cut off by a killed run, is left out)."""
    with Path(path).open(encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip() and line.endswith("\n")]
