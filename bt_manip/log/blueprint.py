"""The default layout of a run recording in the rerun viewer.

Left: the tree (graph coloured by status) over the status lanes per node. Middle: the 3D scene over
the camera images. Right: forces, speeds and the distance to the person over the text log (safety
events, failures with reasons, status transitions). The time panel starts on the ``tick`` timeline.
"""

from __future__ import annotations

import rerun.blueprint as rrb


def _history(*timelines: str) -> rrb.VisibleTimeRanges:
    """Everything from the start of the run up to the time cursor."""
    return rrb.VisibleTimeRanges([
        rrb.VisibleTimeRange(t, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative())
        for t in timelines
    ])


def default_blueprint(has_camera: bool = True) -> rrb.Blueprint:
    scene = rrb.Spatial3DView(
        name="scene", origin="world",
        overrides={"world/tcp/path": _history("tick", "sim_time")},
    )
    middle = [scene]
    if has_camera:
        middle.append(rrb.Horizontal(
            rrb.Spatial2DView(name="camera rgb", origin="world/camera", contents="$origin/rgb"),
            rrb.Spatial2DView(name="camera depth", origin="world/camera", contents="$origin/depth"),
            rrb.Spatial2DView(name="camera segmentation", origin="world/camera", contents="$origin/segmentation"),
        ))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.GraphView(name="tree", origin="tree"),
                rrb.StateTimelineView(name="node status and safety mode", origin="/",
                                      contents=["+ status/**", "+ safety/**"]),
                row_shares=[3, 2],
            ),
            rrb.Vertical(*middle, row_shares=[3, 1] if has_camera else None),
            rrb.Vertical(
                rrb.TimeSeriesView(name="forces (N)", origin="signals/force"),
                rrb.TimeSeriesView(name="speed (m/s) and speed scale", origin="signals/speed"),
                rrb.TimeSeriesView(name="distance to person (m)", origin="signals/human"),
                rrb.TextLogView(name="events", origin="log"),
            ),
            column_shares=[3, 4, 3],
        ),
        rrb.TimePanel(timeline="tick"),
        collapse_panels=False,
    )
