"""Frame -> object estimates: segment, back-project, fit the category's shape model."""

from __future__ import annotations

import math

import numpy as np

from ..plant.camera import Frame
from ..plant.scene import CATEGORY_MODELS
from ..skills.types import ObjectEstimate
from .fit import Fit, fit_box, fit_container, fit_cylinder, fit_mug
from .points import backproject, pixel_footprint_m, support_height

#: Fewer pixels than this and an instance counts as not seen (too occluded or too far to fit).
MIN_PIXELS = 30

#: An instance whose outline runs along a nearer object for more than this share of its length
#: is partly hidden (table and floor excluded: the object stands on them).
OCCLUDED_OUTLINE = 0.10
#: A neighbour this much nearer to the camera (m) than the instance's edge pixel hides it there.
OCCLUSION_DEPTH_M = 0.01
#: Under occlusion the fit's statistical spread counts at this many standard deviations: the hidden
#: part could pull the fit (measured on table_clear seed 3: a cup half behind the bottle fitted
#: with a 51 mm radius for its 35 mm, 16 mm off, with a 1-sigma spread of 8 mm).
OCCLUDED_SIGMAS = 3.0


def occluded_outline(frame: Frame, mask: np.ndarray) -> float:
    """Share of the outline of ``mask`` along which a nearer object (not the table) hides it."""
    seg, z = frame.segmentation, frame.depth_m
    hiders = [i for i, (_, cat) in frame.labels.items() if cat != "table"]
    H, W = mask.shape
    edge_total = hidden = 0
    for dv, du in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        here = (slice(max(0, -dv), H - max(0, dv)), slice(max(0, -du), W - max(0, du)))
        there = (slice(max(0, dv), H - max(0, -dv)), slice(max(0, du), W - max(0, -du)))
        edge = mask[here] & ~mask[there]
        edge_total += int(edge.sum())
        with np.errstate(invalid="ignore"):
            nearer = z[there] < z[here] - OCCLUSION_DEPTH_M
        hidden += int((edge & nearer & np.isin(seg[there], hiders)).sum())
    return hidden / edge_total if edge_total else 0.0

FITTERS = {"cylinder": fit_cylinder, "box": fit_box, "mug": fit_mug, "container": fit_container}


def estimate_instance(frame: Frame, instance: int) -> ObjectEstimate | None:
    """Fit the shape model of one segmented instance; None when too few pixels are seen."""
    name, category = frame.labels[instance]
    model = CATEGORY_MODELS.get(category)
    if model is None:
        return None
    mask = frame.segmentation == instance
    if int(mask.sum()) < MIN_PIXELS:
        return None
    pts = backproject(frame, mask)
    if len(pts) < MIN_PIXELS:
        return None
    support, _ = support_height(frame, np.median(pts[:, :2], axis=0))
    if not math.isfinite(support):
        support = float(np.min(pts[:, 2]))
    fit: Fit = FITTERS[model](pts, support)
    cam = frame.world_from_camera[:3, 3]
    rng = float(np.linalg.norm(fit.center_m - cam))
    px = pixel_footprint_m(frame, rng)
    # Expected horizontal error: statistical spread, the fit's residual, and a quarter pixel of
    # quantisation bias (edges are where the pixels stop).
    hidden = occluded_outline(frame, mask) if model != "container" else 0.0
    k = OCCLUDED_SIGMAS if hidden > OCCLUDED_OUTLINE else 1.0
    unc = (math.sqrt((k * fit.position_std_m) ** 2 + (0.5 * fit.rms_m) ** 2 + (0.25 * px) ** 2)
           if math.isfinite(fit.rms_m) else px)
    if hidden > OCCLUDED_OUTLINE:
        fit.features["occluded_outline"] = round(hidden, 3)
    # Cut off by the image border: part of the object is out of view, the fit cannot be trusted.
    truncated = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    if truncated:
        unc = max(unc, 2.0 * max(fit.size_m.values()))
        fit.features["truncated"] = True
    return ObjectEstimate(
        name=name, shape=model, position_m=tuple(float(v) for v in fit.center_m), yaw_rad=float(fit.yaw_rad),
        size_m=fit.size_m, uncertainty_m=float(unc), source="camera", support_z_m=float(support),
        category=category, yaw_uncertainty_rad=float(fit.yaw_std_rad), n_points=int(fit.n_points),
        features=dict(fit.features), sim_time_s=frame.sim_time_s,
    )


def inside(est: ObjectEstimate, container: ObjectEstimate) -> bool:
    """Is the centre of ``est`` over the footprint of ``container``?"""
    c, s = math.cos(container.yaw_rad), math.sin(container.yaw_rad)
    dx = est.position_m[0] - container.position_m[0]
    dy = est.position_m[1] - container.position_m[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return abs(lx) <= container.size_m["x_m"] / 2 and abs(ly) <= container.size_m["y_m"] / 2


def detect_all(frame: Frame) -> list[ObjectEstimate]:
    """Every instance of a known category in view, containers included, in label order."""
    out = []
    for inst in frame.instances():
        _, cat = frame.labels[inst]
        if cat not in CATEGORY_MODELS:
            continue
        est = estimate_instance(frame, inst)
        if est is not None:
            out.append(est)
    return out
