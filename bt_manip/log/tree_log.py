"""The behaviour tree in a rerun recording: a graph coloured by status, and a status lane per node.

Entities:

* ``tree``: ``GraphEdges`` (static) and ``GraphNodes`` with fixed positions (a layered tree layout:
  x by leaf order, y by depth, so the picture does not move), labelled ``name`` / ``STATUS`` (and the
  failure reason), coloured by status. Logged on the first tick and on every tick where a status,
  reason or label changed.
* ``status/<NN>_<name>``: one ``StateChange`` per status transition of node number ``NN`` (tree
  order), shown as coloured lanes by the state-timeline view; ``AnyValues`` (static) give the node's
  ``path`` and ``kind``.
* ``log/tree``: a ``TextLog`` line per transition with the node's feedback message.
"""

from __future__ import annotations

import numpy as np
import py_trees
import rerun as rr
from py_trees.common import Status

from .scene3d import safe_part

STATUS_COLORS = {
    "SUCCESS": (60, 180, 75, 255),
    "FAILURE": (220, 50, 50, 255),
    "RUNNING": (240, 180, 40, 255),
    "INVALID": (150, 150, 150, 255),
    "EXCEPTION": (150, 30, 160, 255),
}
STATE_VALUES = ["INVALID", "RUNNING", "SUCCESS", "FAILURE", "EXCEPTION"]
_NAMES = {s: (s.name, s.name) for s in Status}


def node_id(node: py_trees.behaviour.Behaviour, parent: str | None) -> str:
    return getattr(node, "bt_path", None) or f"{parent or ''}/{node.name}"


def walk(root: py_trees.behaviour.Behaviour):
    """(id, node, parent id, depth) in depth-first order; ids are the nodes' tree paths (stable,
    made unique with ``#k`` should two nodes share a path)."""
    out = []
    seen: dict[str, int] = {}

    def visit(n, parent, depth):
        nid = node_id(n, parent)
        if nid in seen:
            seen[nid] += 1
            nid = f"{nid}#{seen[nid]}"
        else:
            seen[nid] = 0
        out.append((nid, n, parent, depth))
        for c in n.children:
            visit(c, nid, depth + 1)

    visit(root, None, 0)
    return out


def tree_layout(nodes) -> list[tuple[float, float]]:
    """Positions for a layered layout: leaves evenly spaced, parents centred over their children."""
    kids: dict[str, list[int]] = {}
    for i, (_, _, parent, _) in enumerate(nodes):
        if parent is not None:
            kids.setdefault(parent, []).append(i)
    xs: dict[str, float] = {}
    next_leaf = [0.0]

    def place(i):
        nid = nodes[i][0]
        ch = kids.get(nid, [])
        if not ch:
            xs[nid] = next_leaf[0]
            next_leaf[0] += 1.0
        else:
            for j in ch:
                place(j)
            xs[nid] = float(np.mean([xs[nodes[j][0]] for j in ch]))

    place(0)
    return [(xs[nid] * 170.0, depth * 100.0) for nid, _, _, depth in nodes]


def layout_bounds(positions, margin: float = 110.0) -> tuple[float, float, float, float]:
    xs = [x for x, _ in positions]
    ys = [y for _, y in positions]
    return (min(xs) - margin, max(xs) + margin, min(ys) - margin / 2, max(ys) + margin / 2)


def state_entity(i: int, node, n: int = 100) -> str:
    """``status/<i>_<name>``, ``i`` zero-padded so that the lanes sort in tree order."""
    return f"status/{i:0{max(2, len(str(n - 1)))}d}_{safe_part(node.name)}"


class TreeLogger:
    """Logs the tree of one run; :meth:`tick` logs what changed since the previous call."""

    def __init__(self, rec: rr.RecordingStream, root: py_trees.behaviour.Behaviour):
        self.rec = rec
        self.nodes = walk(root)
        self.ids = [nid for nid, *_ in self.nodes]
        self.positions = tree_layout(self.nodes)
        self.entities = [state_entity(i, n, len(self.nodes)) for i, (_, n, _, _) in enumerate(self.nodes)]
        edges = [(parent, nid) for nid, _, parent, _ in self.nodes if parent is not None]
        rec.log("tree", rr.GraphEdges(edges, graph_type="directed"), static=True)
        config = rr.StateConfiguration(values=STATE_VALUES, colors=[STATUS_COLORS[v] for v in STATE_VALUES])
        for ent, (nid, n, _, _) in zip(self.entities, self.nodes):
            rec.log(ent, config, rr.AnyValues(path=nid, kind=getattr(n, "bt_kind", type(n).__name__)),
                    static=True)
        self.last: list[tuple[str, str] | None] = [None] * len(self.nodes)
        #: Node ids marked as having raised an exception (set by the recorder at the end).
        self.exception_nodes: set[str] = set()

    def _state(self, nid: str, node) -> tuple[str, str]:
        """(status, label): the status name, and with the reason for a failure."""
        status = node.status
        if status is not Status.FAILURE:
            if self.exception_nodes and nid in self.exception_nodes:
                return "EXCEPTION", "EXCEPTION"
            return _NAMES[status]
        if nid in self.exception_nodes:
            return "EXCEPTION", "EXCEPTION"
        reason = getattr(node, "reason", None)
        return "FAILURE", f"FAILURE: {reason}" if reason else "FAILURE"

    def tick(self, tick: int, t: float, force: bool = False) -> None:
        rec = self.rec
        changed = False
        last = self.last
        for i, (nid, node, _, _) in enumerate(self.nodes):
            st = self._state(nid, node)
            prev = last[i]
            if st == prev:
                continue
            if not changed:
                changed = True
                rec.set_time("tick", sequence=tick)
                rec.set_time("sim_time", duration=t)
            last[i] = st
            rec.log(self.entities[i], rr.StateChange(state=[st[0]]))
            fb = node.feedback_message
            rec.log("log/tree", rr.TextLog(f"{nid}: {prev[1] if prev else '-'} -> {st[1]}" + (f" | {fb}" if fb else ""),
                                           level="WARN" if st[0] in ("FAILURE", "EXCEPTION") else "DEBUG"))
        if changed or force:
            rec.set_time("tick", sequence=tick)
            rec.set_time("sim_time", duration=t)
            labels = [f"{node.name}\n{st[1]}" for (_, node, _, _), st in zip(self.nodes, last)]
            colors = [STATUS_COLORS[st[0]] for st in last]
            rec.log("tree", rr.GraphNodes(self.ids, positions=self.positions, labels=labels, colors=colors,
                                          show_labels=True))

    def statuses(self) -> dict[str, str]:
        """The node statuses as last logged, by node id."""
        return {nid: (st[0] if st else "INVALID") for nid, st in zip(self.ids, self.last)}
