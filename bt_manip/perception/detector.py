"""Frame -> object estimates: segment, back-project, fit the category's shape model."""

from __future__ import annotations

import math

import numpy as np

from ..plant.camera import Frame
from ..plant.scene import CATEGORY_MODELS
from ..types import ObjectEstimate
from .cloud import MAX_CLOUD_POINTS, cloud_with_normals, shadow_bound, sphere_surface, subsample
from .fit import Fit, fit_box, fit_container, fit_cylinder, fit_mug, fit_sphere, long_side_yaw, min_area_rect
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


def occluded_edge(frame: Frame, mask: np.ndarray) -> tuple[float, np.ndarray]:
    """Share of the outline of ``mask`` along which a nearer object (not the table) hides it, and
    the mask of those hidden edge pixels."""
    seg, z = frame.segmentation, frame.depth_m
    hiders = [i for i, (_, cat) in frame.labels.items() if cat != "table"]
    H, W = mask.shape
    edge_total = hidden = 0
    hidden_px = np.zeros_like(mask)
    for dv, du in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        here = (slice(max(0, -dv), H - max(0, dv)), slice(max(0, -du), W - max(0, du)))
        there = (slice(max(0, dv), H - max(0, -dv)), slice(max(0, du), W - max(0, -du)))
        edge = mask[here] & ~mask[there]
        edge_total += int(edge.sum())
        with np.errstate(invalid="ignore"):
            nearer = z[there] < z[here] - OCCLUSION_DEPTH_M
        hid = edge & nearer & np.isin(seg[there], hiders)
        hidden += int(hid.sum())
        hidden_px[here] |= hid
    return (hidden / edge_total if edge_total else 0.0), hidden_px


def occluded_outline(frame: Frame, mask: np.ndarray) -> float:
    """Share of the outline of ``mask`` along which a nearer object (not the table) hides it."""
    return occluded_edge(frame, mask)[0]


FITTERS = {"cylinder": fit_cylinder, "box": fit_box, "mug": fit_mug, "container": fit_container,
           "sphere": fit_sphere}

#: Categories the segmentation reports that are not objects (never estimated).
NOT_OBJECTS = ("table", "robot", "person")
#: A shape model is used only when it explains the points: at least this share of them within 3
#: fit scales (4.5 mm) of its surface ...
MIN_EXPLAINED = 0.90
#: ... and an RMS distance of those inliers below this (m). Otherwise the estimate is model-free.
#: Measured with the default camera (1 mm depth noise at 1 m): the right model explains 96.7-100 %
#: of the points at 0.4-0.8 mm RMS (cups, bottles, boxes of table_clear seeds 0-14 at 100 %; the mug
#: of table_mug seeds 0-39 at 96.7-99.8 %, 0.45-0.79 mm); a 60 mm ball labelled box or cylinder
#: 87-95 % at 2.2-2.3 mm. The RMS separates the two with margin on both sides; the share only
#: catches fits that leave a tenth of the object unexplained. Neither limit sits next to a
#: measured right-model case, so a last-bit difference in the fit cannot flip the decision.
MAX_RMS_M = 0.0015
#: At most this many points of the bound are kept (an even stride).
MAX_BOUND_POINTS = 2500


def model_of(category: str) -> str:
    """The shape model perception fits to a category; ``points`` (no model) for any other."""
    return CATEGORY_MODELS.get(category, "points")


def estimate_instance(frame: Frame, instance: int) -> ObjectEstimate | None:
    """Estimate one segmented instance; None when too few pixels are seen.

    The category's shape model is fitted; when it does not explain the points (see
    ``MIN_EXPLAINED``, ``MAX_RMS_M``), or the category has none, the estimate is model-free
    (shape ``points``: see :func:`model_free`), with ``features['model_rejected']`` saying why.
    """
    name, category = frame.labels[instance]
    model = model_of(category)
    mask = frame.segmentation == instance
    if int(mask.sum()) < MIN_PIXELS:
        return None
    pts = backproject(frame, mask)
    if len(pts) < MIN_PIXELS:
        return None
    support, _ = support_height(frame, np.median(pts[:, :2], axis=0))
    if not math.isfinite(support):
        support = float(np.min(pts[:, 2]))
    cam = frame.world_from_camera[:3, 3]
    px = pixel_footprint_m(frame, float(np.linalg.norm(np.median(pts, axis=0) - cam)))
    hidden, hidden_px = occluded_edge(frame, mask) if model != "container" else (0.0, None)
    truncated = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    rejected = None
    if model != "points":
        if model == "box":
            # The outline where a nearer object hides the box is the occluder's, not the box's.
            occ = backproject(frame, hidden_px) if hidden_px is not None and hidden_px.any() else None
            fit: Fit = fit_box(pts, support, edge_m=px, not_outline=occ)
        else:
            fit = FITTERS[model](pts, support)
        if model != "container" and (fit.explained < MIN_EXPLAINED or not fit.rms_m <= MAX_RMS_M):
            rejected = (f"{model} model does not explain the points ({fit.explained:.0%} within 4.5 mm of it, "
                        f"{MIN_EXPLAINED:.0%} needed; RMS {fit.rms_m * 1000:.1f} mm)")
        else:
            return _from_fit(frame, fit, name, category, model, support, px, hidden, truncated, mask)
    return model_free(frame, mask, pts, name, category, support, px, hidden, truncated, rejected)


def _from_fit(frame, fit: Fit, name, category, model, support, px, hidden, truncated, mask) -> ObjectEstimate:
    cam = frame.world_from_camera[:3, 3]
    px = pixel_footprint_m(frame, float(np.linalg.norm(fit.center_m - cam)))
    # Expected horizontal error: statistical spread, the fit's residual, and a quarter pixel of
    # quantisation bias (edges are where the pixels stop).
    k = OCCLUDED_SIGMAS if hidden > OCCLUDED_OUTLINE else 1.0
    unc = (math.sqrt((k * fit.position_std_m) ** 2 + (0.5 * fit.rms_m) ** 2 + (0.25 * px) ** 2)
           if math.isfinite(fit.rms_m) else px)
    if hidden > OCCLUDED_OUTLINE:
        fit.features["occluded_outline"] = round(hidden, 3)
    # Cut off by the image border: part of the object is out of view, the fit cannot be trusted.
    if truncated:
        unc = max(unc, 2.0 * max(fit.size_m.values()))
        fit.features["truncated"] = True
    feats = dict(fit.features)
    feats["explained"] = round(fit.explained, 3)
    if model == "sphere":
        # The model's surface is the bound and the cloud the planner samples contacts on.
        r = fit.size_m["radius_m"]
        surf, nrm = sphere_surface(fit.center_m, r)
        feats.update({"points": surf, "normals": nrm, "bound": surf})
    return ObjectEstimate(
        name=name, shape=model, position_m=tuple(float(v) for v in fit.center_m), yaw_rad=float(fit.yaw_rad),
        size_m=fit.size_m, uncertainty_m=float(unc), source="camera", support_z_m=float(support),
        category=category, yaw_uncertainty_rad=float(fit.yaw_std_rad), n_points=int(fit.n_points),
        features=feats, sim_time_s=frame.sim_time_s,
    )


def model_free(frame: Frame, mask: np.ndarray, pts: np.ndarray, name: str, category: str, support: float,
               px: float, hidden: float, truncated: bool, rejected: str | None = None) -> ObjectEstimate:
    """The estimate without a shape model: the cloud with normals, and its shadow bound.

    ``features``: ``points`` and ``normals`` (the seen surface, at most ``MAX_CLOUD_POINTS``),
    ``bound`` (the seen points and the shadow they cast down to the support: see
    :mod:`bt_manip.perception.cloud`). ``position_m``, ``yaw_rad`` and ``size_m`` (x_m the long
    side, y_m, z_m) are the bound's smallest oriented box on the support. The position is as
    exact as the outline (half a pixel); hidden behind a nearer object or cut by the image border,
    the bound is not conservative and the uncertainty is half the object's size or more.
    """
    cam = frame.world_from_camera[:3, 3]
    cloud, normals = cloud_with_normals(frame, mask)
    if len(cloud) < 10:
        cloud, normals = pts, np.tile((cam - pts.mean(0)) / np.linalg.norm(cam - pts.mean(0)), (len(pts), 1))
    keep = subsample(len(cloud), MAX_CLOUD_POINTS)
    cloud, normals = cloud[keep], normals[keep]
    seen = pts[subsample(len(pts), MAX_CLOUD_POINTS)]
    bound = shadow_bound(seen, cam, support)
    bound = bound[subsample(len(bound), MAX_BOUND_POINTS)]
    c, yaw, half = min_area_rect(bound[:, :2])
    yaw, hx, hy = long_side_yaw(yaw, float(half[0]), float(half[1]))
    top = float(np.percentile(pts[:, 2], 99.5))
    h = max(top - support, 0.002)
    unc = 0.5 * px
    feats: dict = {"points": cloud.astype(np.float64), "normals": normals.astype(np.float64), "bound": bound,
                   "seen_top_z_m": top}
    if rejected:
        feats["model_rejected"] = rejected
    size = {"x_m": 2 * hx, "y_m": 2 * hy, "z_m": h}
    if hidden > OCCLUDED_OUTLINE:
        feats["occluded_outline"] = round(hidden, 3)
        unc = max(unc, 0.5 * max(2 * hx, 2 * hy))
    if truncated:
        feats["truncated"] = True
        unc = max(unc, 2.0 * max(size.values()))
    return ObjectEstimate(
        name=name, shape="points", position_m=(float(c[0]), float(c[1]), support + h / 2), yaw_rad=float(yaw),
        size_m=size, uncertainty_m=float(unc), source="camera", support_z_m=float(support), category=category,
        yaw_uncertainty_rad=0.0, n_points=int(len(pts)), features=feats, sim_time_s=frame.sim_time_s,
    )


def inside(est: ObjectEstimate, container: ObjectEstimate) -> bool:
    """Is the centre of ``est`` over the footprint of ``container``?"""
    c, s = math.cos(container.yaw_rad), math.sin(container.yaw_rad)
    dx = est.position_m[0] - container.position_m[0]
    dy = est.position_m[1] - container.position_m[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return abs(lx) <= container.size_m["x_m"] / 2 and abs(ly) <= container.size_m["y_m"] / 2


def detect_all(frame: Frame) -> list[ObjectEstimate]:
    """Every object instance in view (any category but the table, the robot and people),
    containers included, in label order."""
    out = []
    for inst in frame.instances():
        _, cat = frame.labels[inst]
        if cat in NOT_OBJECTS:
            continue
        est = estimate_instance(frame, inst)
        if est is not None:
            out.append(est)
    return out
