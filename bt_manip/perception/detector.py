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
    unc = math.sqrt(fit.position_std_m ** 2 + (0.5 * fit.rms_m) ** 2 + (0.25 * px) ** 2) if math.isfinite(fit.rms_m) else px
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
