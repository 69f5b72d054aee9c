"""Tests of the detector factory (vision.features): one interface for surf, sift and orb."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import skimage.data

from vision.features import DETECTORS, create_detector
from vision.surf import Surf

EXPECTED = {  # name -> (norm, descriptor dtype, descriptor width)
    "surf": (cv2.NORM_L2, np.float32, 64),
    "sift": (cv2.NORM_L2, np.float32, 128),
    "orb": (cv2.NORM_HAMMING, np.uint8, 32),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_common_interface_and_norm(name: str) -> None:
    norm, dtype, width = EXPECTED[name]
    det = create_detector(name)
    assert det.name == name and det.norm == norm and det.descriptor_size == width
    img = skimage.data.camera()
    kps, desc = det.detect_and_compute(img, None)
    assert len(kps) > 100 and desc.shape == (len(kps), width) and desc.dtype == dtype
    # The advertised norm really is the one that matches: the image against a shifted copy.
    shifted = np.ascontiguousarray(np.roll(img, (5, 7), axis=(0, 1)))
    kb, db = det.detect_and_compute(shifted)
    good = [m for m in det.matcher(cross_check=True).match(desc, db)
            if np.hypot(kb[m.trainIdx].pt[0] - kps[m.queryIdx].pt[0] - 7,
                        kb[m.trainIdx].pt[1] - kps[m.queryIdx].pt[1] - 5) < 1.5]  # fmt: skip
    assert len(good) > 0.5 * min(len(kps), len(kb))


def test_surf_is_the_default_and_takes_surf_parameters() -> None:
    det = create_detector(hessian_threshold=500.0, upright=True, max_keypoints=50)
    assert det.name == "surf" and isinstance(det.impl, Surf)
    assert det.impl.hessian_threshold == 500.0 and det.impl.upright
    kps, desc = det.detect_and_compute(skimage.data.camera())
    assert len(kps) == 50 and all(k.angle == 0.0 for k in kps)
    assert create_detector("SURF", extended=True).descriptor_size == 128  # names are case-blind


def test_opencv_parameters_pass_through() -> None:
    kps, _ = create_detector("orb", nfeatures=40).detect_and_compute(skimage.data.camera())
    assert 0 < len(kps) <= 40
    kps, _ = create_detector("sift", nfeatures=25).detect_and_compute(skimage.data.camera())
    assert 0 < len(kps) <= 30  # SIFT may keep ties at the cut


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_mask_and_empty_results(name: str) -> None:
    _, _, width = EXPECTED[name]
    det = create_detector(name)
    img = skimage.data.camera()
    mask = np.zeros(img.shape, bool)
    mask[:, :256] = True
    kps, desc = det.detect_and_compute(img, mask)
    assert len(kps) > 10 and all(k.pt[0] < 256 + 1 for k in kps)
    kps, desc = det.detect_and_compute(np.full((120, 160), 77, np.uint8))
    assert kps == [] and desc.shape == (0, width)  # OpenCV's None normalised to an empty array


def test_unknown_name_lists_the_choices() -> None:
    with pytest.raises(ValueError, match="choose one of \\['orb', 'sift', 'surf'\\]"):
        create_detector("akaze")
    assert sorted(DETECTORS) == ["orb", "sift", "surf"]


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_parameters_and_images_raise_value_error(name: str) -> None:
    with pytest.raises(ValueError, match=f"bad parameters for detector '{name}'"):
        create_detector(name, no_such_option=1)
    with pytest.raises(ValueError, match="uint8, got dtype float32"):
        create_detector(name).detect_and_compute(np.zeros((64, 64), np.float32))
