"""Contrast normalisation before features: a hazed frame is found only with CLAHE on both sides."""

from __future__ import annotations

import numpy as np
import pytest
from vision_synth import Approach, reference_frames, render

from vision.geometry import polygon_iou
from vision.references import BankError, ReferenceBank, normalise_contrast
from vision.roi import RoiDetector


def _bank(contrast: str, floor: bool = True) -> ReferenceBank:
    """``floor`` False: SURF's fixed threshold alone (no min_hessian_threshold), as before the floor."""
    refs = reference_frames()
    params = None if floor else {"min_hessian_threshold": None}
    return ReferenceBank.build([f.image for f in refs], [f.polygon for f in refs], params=params, contrast=contrast)


def _hazed(image: np.ndarray, keep: float = 0.2, veil: float = 190.0) -> np.ndarray:
    """Fog as a veil: the scene keeps ``keep`` of its contrast under a uniform grey."""
    return (keep * image.astype(np.float64) + (1.0 - keep) * veil).round().astype(np.uint8)


def test_clahe_stretches_a_low_contrast_image_and_none_leaves_it() -> None:
    rng = np.random.default_rng(0)
    gray = (180 + rng.integers(0, 12, (90, 160))).astype(np.uint8)
    assert normalise_contrast(gray, "none") is gray
    out = normalise_contrast(gray, "clahe")
    assert out.shape == gray.shape and out.dtype == np.uint8
    assert float(out.std()) > 2.0 * float(gray.std())
    with pytest.raises(ValueError, match="contrast must be one of none, clahe"):
        normalise_contrast(gray, "gamma")


def test_hazed_runway_is_found_with_clahe_and_not_without() -> None:
    a = Approach(distance_m=1100, lateral_m=15, yaw_deg=1.5, glide_deg=5.0)
    f = render(a, seed=0)
    hazed = _hazed(f.image)
    # at SURF's fixed threshold
    plain = RoiDetector(_bank("none", floor=False)).detect(hazed)
    assert plain.roi is None and "ratio-test matches" in plain.reason
    res = RoiDetector(_bank("clahe", floor=False)).detect(hazed)
    assert res.roi is not None, res.reason
    assert polygon_iou(res.roi.polygon, f.polygon) > 0.8
    # the threshold floor (the default) finds it without CLAHE too: it fills the keypoint budget
    floored = RoiDetector(_bank("none")).detect(hazed)
    assert floored.roi is not None, floored.reason
    assert polygon_iou(floored.roi.polygon, f.polygon) > 0.8


def test_contrast_is_saved_checked_and_in_the_digest(tmp_path) -> None:  # noqa: ANN001 - pytest fixture
    refs = reference_frames()[:2]
    imgs, polys = [f.image for f in refs], [f.polygon for f in refs]
    plain = ReferenceBank.build(imgs, polys, detector="orb")
    clahe = ReferenceBank.build(imgs, polys, detector="orb", contrast="clahe", cache_dir=tmp_path / "b")
    assert plain.references[0].digest != clahe.references[0].digest
    loaded = ReferenceBank.load(tmp_path / "b", contrast="clahe")
    assert loaded.contrast == "clahe"
    np.testing.assert_array_equal(loaded.references[0].descriptors, clahe.references[0].descriptors)
    with pytest.raises(BankError, match="built with contrast 'clahe', asked for 'none'"):
        ReferenceBank.load(tmp_path / "b", contrast="none")
    plain.save(tmp_path / "p")
    assert "contrast" not in (tmp_path / "p" / "manifest.json").read_text()  # old banks stay as they were
    assert ReferenceBank.load(tmp_path / "p").contrast == "none"
    with pytest.raises(BankError, match="contrast must be one of"):
        ReferenceBank.build(imgs, polys, contrast="hist")
