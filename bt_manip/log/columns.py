"""Per-tick values collected in memory and sent to rerun as columns every few ticks.

``rr.log`` costs tens of microseconds per call in Python; ``send_columns`` sends many rows of one
entity at once. A :class:`ColumnBatch` keeps, per entity, the tick, the sim time and the values of
each row, and sends them when :meth:`ColumnBatch.flush` is called (the recorder does so every few
ticks and at the end of the run, so at most a few ticks are ever held in memory).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import rerun as rr


@dataclass
class _Rows:
    make: Callable[[list], rr.ComponentColumnList | list]
    #: (tick, sim time, value); one append per row, so an interrupt never leaves a partial row.
    rows: list = field(default_factory=list)


def _scalars(values: list) -> rr.ComponentColumnList:
    return rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64))


def _transforms(values: list) -> rr.ComponentColumnList:
    arr = np.asarray(values, dtype=np.float64)
    return rr.Transform3D.columns(translation=arr[:, :3], quaternion=arr[:, 3:7])


def _segments(values: list) -> rr.ComponentColumnList:
    return rr.LineStrips3D.columns(strips=np.asarray(values, dtype=np.float32))


def _points(values: list) -> rr.ComponentColumnList:
    return rr.Points3D.columns(positions=np.asarray(values, dtype=np.float32))


class ColumnBatch:
    """Rows per entity, sent with ``send_columns`` on the timelines ``tick`` and ``sim_time``."""

    def __init__(self, rec: rr.RecordingStream):
        self.rec = rec
        self._rows: dict[str, _Rows] = {}
        self._index_cache: dict = {}

    def _add(self, entity: str, make, tick: int, t: float, value) -> None:
        rows = self._rows.get(entity)
        if rows is None:
            rows = self._rows[entity] = _Rows(make)
        rows.rows.append((tick, t, value))

    def scalar(self, entity: str, tick: int, t: float, value: float) -> None:
        self._add(entity, _scalars, tick, t, float(value))

    def transform(self, entity: str, tick: int, t: float, pos, quat_xyzw) -> None:
        """A pose: translation (m) and rotation (quaternion x, y, z, w) relative to the parent."""
        self._add(entity, _transforms, tick, t, (*pos, *quat_xyzw))

    def segment(self, entity: str, tick: int, t: float, a, b) -> None:
        """One line segment from ``a`` to ``b`` (a strip of two points)."""
        self._add(entity, _segments, tick, t, (tuple(a), tuple(b)))

    def point(self, entity: str, tick: int, t: float, p) -> None:
        self._add(entity, _points, tick, t, tuple(p))

    def __len__(self) -> int:
        return sum(len(r.rows) for r in self._rows.values())

    def _index(self, ticks: tuple, times: tuple) -> list:
        """The two time columns; entities sampled on the same ticks share them."""
        key = (ticks[0], ticks[-1], len(ticks))
        hit = self._index_cache.get(key)
        if hit is not None and hit[0] == ticks:
            return hit[1]
        ns = np.round(np.asarray(times, dtype=np.float64) * 1e9).astype("timedelta64[ns]")
        cols = [rr.TimeColumn("tick", sequence=np.asarray(ticks, dtype=np.int64)),
                rr.TimeColumn("sim_time", duration=ns)]
        self._index_cache[key] = (ticks, cols)
        return cols

    def flush(self) -> None:
        self._index_cache: dict = {}
        for entity, rows in self._rows.items():
            if not rows.rows:
                continue
            pending = list(rows.rows)
            ticks, times, values = zip(*pending)
            self.rec.send_columns(entity, indexes=self._index(ticks, times), columns=rows.make(list(values)))
            del rows.rows[:len(pending)]  # only once sent: an interrupt above loses nothing
