"""Sensor and windscreen degradations for the edge evaluation: seeded, size-keeping, and scored."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sitl.datasets.augment import AUGMENTATIONS, augment
from sitl.errors import InputError


def _scene(h: int = 96, w: int = 128) -> np.ndarray:
    """A runway-like crop: dark trapezoid on green, a sky band."""
    img = np.zeros((h, w, 3), np.uint8)
    img[:] = (70, 110, 60)
    img[: h // 5] = (170, 190, 215)
    cv2.fillConvexPoly(img, np.array([[40, h - 1], [88, h - 1], [70, h // 4], [58, h // 4]], np.int32), (60, 60, 65))
    return img


@pytest.mark.parametrize("name", list(AUGMENTATIONS))
def test_every_class_degrades_seeded_and_keeps_the_size(name: str) -> None:
    img = _scene()
    a = augment(img, name, np.random.default_rng(1))
    b = augment(img, name, np.random.default_rng(1))
    assert a.shape == img.shape and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)  # same seed, same bytes
    assert not np.array_equal(a, img)
    assert not np.array_equal(augment(img, name, np.random.default_rng(2)), a) or name == "grey"


def test_grey_is_monochrome_and_haze_lowers_contrast() -> None:
    img = _scene()
    g = augment(img, "grey", np.random.default_rng(0))
    assert np.array_equal(g[..., 0], g[..., 1]) and np.array_equal(g[..., 1], g[..., 2])
    hz = augment(img, "haze", np.random.default_rng(0))
    assert float(hz.std()) < 0.7 * float(img.std())


def test_bad_names_and_images_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown augmentation 'fisheye'"):
        augment(_scene(), "fisheye", np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"\(h, w, 3\) uint8 RGB"):
        augment(np.zeros((8, 8), np.uint8), "noise", np.random.default_rng(0))
    from sitl.offline.edge_model import augmentation_classes

    assert augmentation_classes("none") == [] and augmentation_classes("all") == list(AUGMENTATIONS)
    assert augmentation_classes("jpeg, h264") == ["jpeg", "h264"]
    with pytest.raises(InputError, match="--augment"):
        augmentation_classes("jpeg,vhs")


@pytest.mark.slow  # ~20 s: loads the shipped forest and scores six methods twice
def test_both_detectors_are_scored_on_each_class() -> None:
    from scenes.types import SurfaceId
    from sitl.datasets.edges import EdgeSample
    from sitl.offline.edge_model import augmented_rows
    from vision.edges import DEFAULT_SF_MODEL

    img = _scene()
    seg = np.full(img.shape[:2], int(SurfaceId.GRASS), np.int32)
    seg[: img.shape[0] // 5] = int(SurfaceId.SKY)
    runway = np.zeros(img.shape[:2], np.uint8)
    cv2.fillConvexPoly(runway, np.array([[40, 95], [88, 95], [70, 24], [58, 24]], np.int32), 1)
    seg[runway > 0] = int(SurfaceId.RUNWAY)
    s = EdgeSample("synth", img, seg, "SYNT", "36", "clear", "roi", (0, 0, 128, 96), 1.0, 1000.0)
    rows = augmented_rows(DEFAULT_SF_MODEL, [s, s], ["noise", "grey"], seed=3, trees=2)
    got = {(r["weather"], r["method"]) for r in rows}
    for cls in ("+noise", "+grey"):
        for method in ("sf", "canny", "canny_blur", "sf_pipe", "canny_auto", "canny_roi"):
            assert (cls, method) in got
    assert all(0.0 <= r["ods_f"] <= 1.0 and r["images"] == 2 for r in rows)
    assert any(r["ods_f"] > 0.2 for r in rows if r["method"] == "sf")  # the boundaries are found at all
