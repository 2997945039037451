"""Read a run recording back (rerun's own ``RrdReader``): for tests, evaluations and scripts.

    rec = read_recording("runs/pick_cup/x.rrd")
    rec.series("signals/force/wrist_n")                 # [(tick, value), ...] sorted by tick
    rec.latest("status/03_approach", "StateChange:state", tick=40)   # ['RUNNING']
    rec.node_statuses(tick=40)                           # {node path: 'RUNNING', ...}
    rec.texts("log/events")                              # [(tick, level, text), ...]

Component columns are named ``Archetype:field`` (``Scalars:scalars``, ``TextLog:text``). Files that
were cut short are read too, up to their last complete message: a file without its footer (the
process was killed, SIGKILL) is streamed; one cut inside a message (a full disk) is read without
the partial message at its end. :func:`rrd_status` says whether a file is complete, and
:func:`truncate_to_complete` cuts a partial message off the end of a file. rerun's own tools read
a file without a footer with ``rerun rrd verify --check-footers false FILE``, and ``rerun rrd
merge FILE -o FIXED.rrd`` writes a copy with the footer.
"""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

import pyarrow as pa

_STREAM_MAGIC = b"RRF2"
_FOOTER_MAGIC = b"RRF2FOOT"
_STREAM_HEADER = 12  # magic, version, encoding options
_MESSAGE_HEADER = 16  # kind (u64), payload length (u64)


def rrd_status(path: str | Path) -> tuple[bool, int]:
    """``(complete, good_bytes)`` of an ``.rrd`` file: ``complete`` when it ends with rerun's
    footer (the stream was closed properly), ``good_bytes`` the length of its complete messages
    (the whole file when nothing is cut off inside a message)."""
    size = os.path.getsize(path)
    good = 0
    complete = False
    with open(path, "rb") as f:
        off = 0
        while off < size:
            f.seek(off)
            head = f.read(_MESSAGE_HEADER)
            if head[:4] == _STREAM_MAGIC and len(head) >= _STREAM_HEADER:
                off += _STREAM_HEADER
                good, complete = off, False
                continue
            if len(head) < _MESSAGE_HEADER:
                break
            kind, n = struct.unpack("<QQ", head)
            if off + _MESSAGE_HEADER + n > size:
                break
            off += _MESSAGE_HEADER + n
            good, complete = off, False
            if kind == 0:  # the end of a stream; its footer follows
                f.seek(off)
                tail = f.read(64)
                at = tail.find(_FOOTER_MAGIC)
                if at < 0 or len(tail) < at + len(_FOOTER_MAGIC) + 4:
                    break
                off += at + len(_FOOTER_MAGIC) + 4
                good, complete = off, True
    return complete and good == size, good


def truncate_to_complete(path: str | Path) -> int:
    """Cut a partial message off the end of ``path``; return the bytes kept."""
    _, good = rrd_status(path)
    if good < os.path.getsize(path):
        os.truncate(path, good)
    return good


class Recording:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        _, good = rrd_status(self.path)
        if good < self.path.stat().st_size:  # cut inside a message: read the complete ones
            with tempfile.TemporaryDirectory(prefix="bt-rrd-") as tmp:
                part = Path(tmp) / self.path.name
                with open(self.path, "rb") as src, open(part, "wb") as dst:
                    shutil.copyfileobj(_Head(src, good), dst)
                self._read(part)
        else:
            self._read(self.path)

    def _read(self, path: Path) -> None:
        import warnings

        from rerun.chunk import RrdReader

        with warnings.catch_warnings():  # "no footer/manifest": expected of a file cut short
            warnings.simplefilter("ignore")
            reader = RrdReader(path)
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


class _Head:
    """The first ``n`` bytes of a binary file, as a readable file."""

    def __init__(self, f, n: int):
        self.f, self.left = f, n

    def read(self, size: int = -1) -> bytes:
        if self.left <= 0:
            return b""
        size = self.left if size < 0 else min(size, self.left)
        data = self.f.read(size)
        self.left -= len(data)
        return data


def read_recording(path: str | Path) -> Recording:
    return Recording(path)
