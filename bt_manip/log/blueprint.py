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


def tree_view(bounds: tuple[float, float, float, float] | None = None) -> rrb.GraphView:
    """The tree at the positions the recorder gives its nodes: every layout force off, so that
    nothing moves; ``bounds`` (x0, x1, y0, y1) frames the whole tree."""
    off = {"enabled": False}
    return rrb.GraphView(
        name="tree", origin="tree",
        visual_bounds=None if bounds is None else rrb.VisualBounds2D(x_range=bounds[:2], y_range=bounds[2:]),
        force_link=rrb.archetypes.ForceLink(**off),
        force_many_body=rrb.archetypes.ForceManyBody(**off),
        force_position=rrb.archetypes.ForcePosition(**off),
        force_collision_radius=rrb.archetypes.ForceCollisionRadius(**off),
        force_center=rrb.archetypes.ForceCenter(**off),
    )


def default_blueprint(has_camera: bool = True,
                      tree_bounds: tuple[float, float, float, float] | None = None) -> rrb.Blueprint:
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
                tree_view(tree_bounds),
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
