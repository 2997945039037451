"""What the skills decided, drawn in the 3D scene: grasp candidates, the chosen grasp, the place target.

Read from the run, never required: the recorder draws what it finds and nothing when it finds
nothing.

* Grasp candidates: any blackboard value of the run that is a grasp or a list of grasps (an object
  with ``position_m``, ``orientation_xyzw`` and ``width_m``, like ``bt_manip.types.Grasp``),
  at ``world/grasps/<key>``: a point per grasp (labelled with its quality and kind) and an arrow
  along its approach direction.
* The chosen grasp: a node's ``chosen`` attribute (the approach skill sets it), at
  ``world/grasps/chosen``: the TCP pose with the open jaws drawn at the grasp width.
* Place targets: blackboard values that are place targets (an object with ``position_m`` and
  ``container``, like ``bt_manip.types.PlaceTarget``, written by ``plan_place``), at
  ``world/place_target/<key>``; a node's ``place_target`` attribute, at ``world/place_target/node``.
* Targets given in the task: every node whose spec has a ``position_m`` (``transport``,
  ``handover``, ...), drawn once at ``world/targets/<NN>_<name>`` (a 2D position stands on the
  table top).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import py_trees
import rerun as rr

FINGER_LEN_M = 0.045


def is_grasp(v: Any) -> bool:
    return all(hasattr(v, a) for a in ("position_m", "orientation_xyzw", "width_m"))


def grasp_list(v: Any) -> list | None:
    if is_grasp(v):
        return [v]
    if isinstance(v, (list, tuple)) and v and is_grasp(v[0]) and all(is_grasp(g) for g in v):
        return list(v)
    return None


def is_place_target(v: Any) -> bool:
    return hasattr(v, "position_m") and hasattr(v, "container") and not is_grasp(v)


def position_of(v: Any) -> np.ndarray | None:
    """A 3D position from a position, a (position, orientation) pair or an object with position_m."""
    if v is None:
        return None
    if hasattr(v, "position_m"):
        v = v.position_m
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        try:
            a = np.asarray(v[0], dtype=float)
        except (TypeError, ValueError, IndexError, KeyError):
            return None
    if a.shape == (3,) and np.all(np.isfinite(a)):
        return a
    if a.ndim == 1 and a.size == 7:  # x y z qx qy qz qw
        return a[:3]
    return None


def _quality_color(q: float) -> tuple[int, int, int, int]:
    q = max(0.0, min(1.0, float(q)))
    return (int(230 * (1 - q)), int(200 * q + 30), 60, 255)


class MarkerLogger:
    """Draws grasp candidates, the chosen grasp and the place target whenever they change."""

    def __init__(self, rec: rr.RecordingStream, namespace: str, nodes: list[py_trees.behaviour.Behaviour],
                 table_z: float | None = None):
        self.rec = rec
        self.prefix = namespace.rstrip("/") + "/"
        self.nodes = nodes
        self.last: dict[str, Any] = {}
        self._keys: list[str] = []
        self._n_storage = -1
        self._spec_targets(table_z)

    def _spec_targets(self, table_z: float | None) -> None:
        for i, node in enumerate(self.nodes):
            spec = getattr(node, "spec", None)
            pos = getattr(spec, "position_m", None) if spec is not None else None
            if pos is None:
                continue
            try:
                a = [float(v) for v in pos]
            except (TypeError, ValueError):
                continue
            if len(a) == 2 and table_z is not None:
                a.append(float(table_z))
            if len(a) != 3:
                continue
            kind = getattr(node, "bt_kind", type(node).__name__)
            self.rec.log(f"world/targets/{i:02d}_{_part(node.name)}",
                         rr.Points3D([a], radii=0.01, colors=[(40, 120, 255, 255)], labels=[f"{kind} target"],
                                     show_labels=True), static=True)

    def _changed(self, key: str, value: Any) -> bool:
        old = self.last.get(key, _MISSING)
        if old is value:
            return False
        try:
            same = bool(old == value)
        except Exception:  # arrays and other values without a boolean ==
            same = False
        self.last[key] = value
        return not same

    def tick(self) -> None:
        """Log what changed; the caller has set the time."""
        storage = py_trees.blackboard.Blackboard.storage
        if len(storage) != self._n_storage:  # a key was added: find this run's keys again
            self._keys = [k for k in storage if k.startswith(self.prefix)]
            self._n_storage = len(storage)
        place = None
        for key in self._keys:
            value = storage.get(key)
            short = key[len(self.prefix):]
            if self.last.get(f"bb:{short}", _MISSING) is value:  # unchanged since the last tick
                continue
            grasps = grasp_list(value)
            if grasps is not None:
                if self._changed(f"bb:{short}", value):
                    self._log_candidates(f"world/grasps/{_part(short)}", grasps)
            elif is_place_target(value):
                if self._changed(f"bb:{short}", value):
                    self._log_place(f"world/place_target/{_part(short)}", value)
            else:
                self.last[f"bb:{short}"] = value  # not drawn; remembered so it is not looked at again
        chosen = None
        for node in self.nodes:
            c = getattr(node, "chosen", None)
            if c is not None and is_grasp(c):
                chosen = c
            t = getattr(node, "place_target", None)
            if t is not None:
                place = t
        if chosen is not None and self._changed("chosen", chosen):
            self._log_chosen(chosen)
        if place is not None and self._changed("place", place):
            self._log_place("world/place_target/node", place)

    def _log_place(self, entity: str, target) -> None:
        pos = position_of(target)
        if pos is None:
            return
        where = getattr(target, "container", None)
        label = f"place target{f' in {where}' if where else ''}"
        self.rec.log(entity, rr.Points3D([pos], radii=0.012, colors=[(40, 120, 255, 255)], labels=[label],
                                         show_labels=True))

    def _log_candidates(self, entity: str, grasps: list) -> None:
        pos = np.array([g.position_m for g in grasps], dtype=float)
        dirs = np.array([getattr(g, "approach_dir", (0.0, 0.0, -1.0)) for g in grasps], dtype=float)
        colors = [_quality_color(getattr(g, "quality", 0.5)) for g in grasps]
        labels = [f"q={getattr(g, 'quality', float('nan')):.2f} {getattr(g, 'kind', '')}" for g in grasps]
        self.rec.log(entity, rr.Points3D(pos, radii=0.006, colors=colors, labels=labels))
        self.rec.log(f"{entity}/approach", rr.Arrows3D(origins=pos - 0.06 * dirs, vectors=0.06 * dirs,
                                                       colors=colors, radii=0.002))

    def _log_chosen(self, g) -> None:
        w = float(g.width_m) / 2
        z0 = -FINGER_LEN_M
        jaws = [
            [(0, -w, z0), (0, -w, 0)],
            [(0, w, z0), (0, w, 0)],
            [(0, -w, z0), (0, w, z0)],
            [(0, 0, z0), (0, 0, z0 - 0.04)],
        ]
        self.rec.log("world/grasps/chosen", rr.Transform3D(translation=g.position_m, quaternion=g.orientation_xyzw))
        self.rec.log("world/grasps/chosen/jaws", rr.LineStrips3D(jaws, radii=0.002, colors=[(40, 200, 255, 255)],
                                                                 labels=[f"chosen {g.width_m * 1000:.0f} mm"]))


_MISSING = object()


def _part(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in name) or "_"
