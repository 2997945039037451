"""Read a run recording back (rerun's own ``RrdReader``): for tests, evaluations and scripts.

    rec = read_recording("runs/pick_cup/x.rrd")
    rec.series("signals/force/wrist_n")                 # [(tick, value), ...] sorted by tick
    rec.latest("status/03_approach", "StateChange:state", tick=40)   # ['RUNNING']
    rec.node_statuses(tick=40)                           # {node path: 'RUNNING', ...}
    rec.texts("log/events")                              # [(tick, level, text), ...]

Component columns are named ``Archetype:field`` (``Scalars:scalars``, ``TextLog:text``). Files that
were cut short (no footer) are read too: the reader streams the chunks.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import pyarrow as pa


class Recording:
    def __init__(self, path: str | Path):
        from rerun.chunk import RrdReader

        self.path = Path(path)
        reader = RrdReader(self.path)
        #: View name -> view class ('Graph', '3D', 'TimeSeries', ...) of the default blueprint.
        self.blueprint_views: dict[str, str] = {}
        for store in reader.blueprints():
            for chunk in reader.stream(store=store):
                b = chunk.to_record_batch()
                if "ViewBlueprint:display_name" in b.schema.names:
                    for name, cls in zip(b.column("ViewBlueprint:display_name").to_pylist(),
                                         b.column("ViewBlueprint:class_identifier").to_pylist()):
                        if name and cls:
                            self.blueprint_views[name[0]] = cls[0]
        #: entity path -> list of (timeline columns as int lists, component columns as python lists)
        self.chunks: dict[str, list[tuple[dict[str, list[int]], dict[str, list[Any]]]]] = defaultdict(list)
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            times: dict[str, list[int]] = {}
            comps: dict[str, list[Any]] = {}
            timelines = set(chunk.timeline_names)
            for name, col in zip(batch.schema.names, batch.columns):
                if name.startswith("rerun.controls"):
                    continue
                if name in timelines:
                    times[name] = col.cast(pa.int64()).to_pylist()
                else:
                    comps[name] = col.to_pylist()
            self.chunks[chunk.entity_path.lstrip("/")].append((times, comps))

    def entities(self) -> list[str]:
        return sorted(self.chunks)

    def rows(self, entity: str, component: str, timeline: str = "tick") -> list[tuple[int | None, Any]]:
        """(time, value) for every row of ``entity`` that has ``component``; static rows have time None.

        Sorted by time (a stable sort, so rows logged later at the same time come later)."""
        out = []
        for times, comps in self.chunks.get(entity.lstrip("/"), []):
            vals = comps.get(component)
            if vals is None:
                continue
            ts = times.get(timeline)
            for i, v in enumerate(vals):
                if v is None:
                    continue
                out.append((None if ts is None else ts[i], v))
        return sorted(out, key=lambda r: -1 if r[0] is None else r[0])

    def static(self, entity: str, component: str) -> Any:
        rows = [v for t, v in self.rows(entity, component) if t is None]
        return rows[-1] if rows else None

    def latest(self, entity: str, component: str, tick: int, timeline: str = "tick") -> Any:
        """The value of ``component`` at ``tick`` (the last row at or before it), or None."""
        best = None
        for t, v in self.rows(entity, component, timeline):
            if t is not None and t <= tick:
                best = v
        return best

    def series(self, entity: str, timeline: str = "tick", component: str = "Scalars:scalars") -> list[tuple[int, float]]:
        """A scalar series as (time, value); ``sim_time`` times are in nanoseconds."""
        return [(t, v[0]) for t, v in self.rows(entity, component, timeline) if t is not None and v]

    def texts(self, entity: str = "log/events", timeline: str = "tick") -> list[tuple[int | None, str, str]]:
        """(time, level, text) of every ``TextLog`` row of ``entity``, in time order."""
        out = []
        for times, comps in self.chunks.get(entity.lstrip("/"), []):
            texts = comps.get("TextLog:text")
            if texts is None:
                continue
            levels = comps.get("TextLog:level") or [None] * len(texts)
            ts = times.get(timeline)
            for i, (v, lv) in enumerate(zip(texts, levels)):
                if v is None:
                    continue
                out.append((None if ts is None else ts[i], (lv[0] if lv else "") or "", v[0]))
        return sorted(out, key=lambda r: -1 if r[0] is None else r[0])

    def status_entities(self) -> dict[str, str]:
        """Node path -> its ``status/...`` entity."""
        out = {}
        for ent in self.entities():
            if ent.startswith("status/"):
                path = self.static(ent, "path")
                if path is not None:
                    out[path[0] if isinstance(path, list) else path] = ent
        return out

    def node_statuses(self, tick: int) -> dict[str, str]:
        """Every node's status at ``tick`` (``INVALID`` before its first change)."""
        out = {}
        for path, ent in self.status_entities().items():
            v = self.latest(ent, "StateChange:state", tick)
            out[path] = v[0] if v else "INVALID"
        return out


def read_recording(path: str | Path) -> Recording:
    return Recording(path)
