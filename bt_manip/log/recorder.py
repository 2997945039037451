"""A rerun recording of a run: the tree with status per tick, TCP and force signals, failures.

The recording streams to its file as the run goes (rerun's file sink), so what was logged survives
however the run ends.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import py_trees
import rerun as rr
from py_trees.common import Status

STATUS_COLORS = {
    Status.SUCCESS: (60, 180, 75, 255),
    Status.FAILURE: (220, 50, 50, 255),
    Status.RUNNING: (240, 180, 40, 255),
    Status.INVALID: (150, 150, 150, 255),
}


def _nodes(root: py_trees.behaviour.Behaviour):
    """(id, node, parent id, depth) in depth-first order; ids are the node paths (stable)."""
    out = []

    def visit(n, parent, depth):
        nid = getattr(n, "bt_path", None) or f"{parent}/{n.name}"
        out.append((nid, n, parent, depth))
        for c in n.children:
            visit(c, nid, depth + 1)

    visit(root, None, 0)
    return out


class RerunRecorder:
    """Observer that writes ``path`` (a ``.rrd`` file)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.rec: rr.RecordingStream | None = None

    def on_start(self, run) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("bt_manip", recording_id=f"{run.task.task}-seed{run.seed}")
        self.rec.save(self.path)
        self.nodes = _nodes(run.tree.root)
        # A stable layered layout: x by leaf order, y by depth.
        xs: dict[str, float] = {}
        leaf_x = [0.0]

        def place(i):
            nid, n, parent, depth = self.nodes[i]
            kids = [j for j, (cid, _, p, _) in enumerate(self.nodes) if p == nid]
            if not kids:
                xs[nid] = leaf_x[0]
                leaf_x[0] += 1.0
            else:
                for j in kids:
                    place(j)
                xs[nid] = float(np.mean([xs[self.nodes[j][0]] for j in kids]))

        place(0)
        self.ids = [nid for nid, *_ in self.nodes]
        self.positions = [(xs[nid] * 160.0, depth * 90.0) for nid, _, _, depth in self.nodes]
        self.labels = [n.name for _, n, _, _ in self.nodes]
        edges = [(p, nid) for nid, _, p, _ in self.nodes if p is not None]
        self.rec.log("tree", rr.GraphEdges(edges, graph_type="directed"), static=True)
        self.last_status: dict[str, Status] = {}

    def _time(self, run) -> None:
        self.rec.set_time("tick", sequence=run.tick)
        self.rec.set_time("sim_time", duration=float(run.sim_time))

    def on_tick(self, run) -> None:
        rec = self.rec
        self._time(run)
        colors = [STATUS_COLORS.get(n.status, STATUS_COLORS[Status.INVALID]) for _, n, _, _ in self.nodes]
        rec.log("tree", rr.GraphNodes(self.ids, positions=self.positions, colors=colors, labels=self.labels))
        for nid, n, _, _ in self.nodes:
            if self.last_status.get(nid) != n.status:
                self.last_status[nid] = n.status
                rec.log(f"status/{nid}", rr.TextLog(n.status.name, level="INFO"))
        plant = run.plant
        if plant is not None:
            pos, _ = plant.arm.tcp_pose()
            rec.log("signals/tcp_speed_mps", rr.Scalars(float(np.linalg.norm(plant.arm.tcp_velocity()))))
            rec.log("signals/speed_limit_mps", rr.Scalars(float(plant.arm.speed_cap_mps)))
            rec.log("signals/wrist_force_n", rr.Scalars(float(plant.wrist.force_n)))
            rec.log("signals/grip_force_n", rr.Scalars(float(plant.grip_force_n())))
            rec.log("world/tcp", rr.Points3D([pos], radii=0.01))
        for f in run.ctx.failures[len(getattr(self, "_seen", [])):]:
            rec.log("events", rr.TextLog(f"{f.node}: {f.reason}: {f.message}", level="WARN"))
        self._seen = list(run.ctx.failures)

    def on_end(self, run, report: dict) -> None:
        if self.rec is None:
            return
        self._time(run)
        fail = report.get("failure")
        summary = f"{report['status']} exit {report['exit_code']}" + (
            f": {fail['node']}: {fail['reason']}: {fail['message']}" if fail else "")
        self.rec.log("events", rr.TextLog(summary, level="ERROR" if fail else "INFO"))
        self.rec.flush()
        self.rec.disconnect()
        report["log"] = str(self.path)
