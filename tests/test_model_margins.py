"""Decisions that must not sit next to a measured case: a last-bit difference in a fit (another
CPU's BLAS kernels) must not flip whether a shape model is used."""

from __future__ import annotations

import numpy as np
import pytest

from bt_manip.perception import detector
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene

from .conftest import SIM


# table_mug seeds whose mug the mug model explains least (96.7-97.5 % of its points, 0.64-0.79 mm
# RMS): the right model, kept with margin on both of the model check's limits.
@pytest.mark.parametrize("seed", [12, 34, 18])
def test_the_mug_model_is_kept_with_margin_on_its_worst_views(seed):
    with Plant(load_scene(SIM / "table_mug.yaml"), seed=seed) as plant:
        frame = plant.capture()
        inst = next(i for i, (name, _) in frame.labels.items() if name == "mug")
        est = detector.estimate_instance(frame, inst)
        pts = detector.backproject(frame, frame.segmentation == inst)
        support, _ = detector.support_height(frame, np.median(pts[:, :2], axis=0))
        fit = detector.FITTERS["mug"](pts, support)
    assert est is not None and est.shape == "mug", est.features.get("model_rejected")
    explained, rms = fit.explained, fit.rms_m
    assert explained >= detector.MIN_EXPLAINED + 0.05, explained
    assert rms <= 0.6 * detector.MAX_RMS_M, rms

