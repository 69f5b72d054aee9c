"""Feature channels must equal OpenCV's RFFeatureGetter bit for bit (the trainer relies on it)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from skimage import data

from vision.sf import features as F


def _opencv_channels(img: np.ndarray) -> np.ndarray:
    h, w = F.shrunk_size(*img.shape[:2])
    out = np.zeros((h, w, F.N_CHANNELS), np.float32)
    cv2.ximgproc.createRFFeatureGetter().getFeatures(img, out, 4, 0, 2, F.N_CHANNELS, 4)
    return out


def _images() -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    photo = (data.astronaut()[100:221, 50:227] / 255.0).astype(np.float32)  # odd sizes
    smooth = cv2.GaussianBlur(rng.random((96, 130, 3), dtype=np.float32), (0, 0), 3)
    return [rng.random((61, 83, 3), dtype=np.float32), photo, smooth]


@pytest.mark.parametrize("index", range(3))
@pytest.mark.parametrize("padded", [False, True])
def test_channels_equal_opencv(index: int, padded: bool) -> None:
    img = _images()[index]
    if padded:
        img = F.pad_image(img)
    ours = F.compute_channels(img)
    ref = _opencv_channels(img)
    assert ours.shape == ref.shape == (*F.shrunk_size(*img.shape[:2]), 13)
    assert np.array_equal(ours, ref), f"max diff {np.abs(ours - ref).max()}"


def test_fast_atan2_matches_opencv() -> None:
    rng = np.random.default_rng(1)
    y, x = rng.normal(size=(2, 3000)).astype(np.float32)
    y[:50] = 0.0
    x[50:100] = 0.0
    ref = np.array([cv2.fastAtan2(float(a), float(b)) for a, b in zip(y, x, strict=True)],
                   np.float32)
    assert np.array_equal(F.fast_atan2_deg(y, x), ref)


def test_feature_id_layout() -> None:
    """Regular id = ch*256 + col*16 + row; self-similarity ids start at 3328 with grid cells
    [1, 4, 8, 11, 14] (cell a: row = pos[a % 5], col = pos[a // 5])."""
    rng = np.random.default_rng(2)
    reg = rng.random((20, 22, 13), dtype=np.float32)
    ss = rng.random((20, 22, 13), dtype=np.float32)
    r0, c0 = np.array([0, 3]), np.array([2, 5])
    x = F.patch_features(reg, ss, r0, c0)
    assert x.shape == (2, F.N_FEATURES) == (2, 7228)
    ch, col, row = 7, 3, 11
    assert np.array_equal(x[:, ch * 256 + col * 16 + row], reg[r0 + row, c0 + col, ch])
    assert list(F.grid_positions()) == [1, 4, 8, 11, 14]
    # first pair of channel 0 is cells (0, 1): (row 1, col 1) - (row 4, col 1)
    assert np.array_equal(x[:, 3328], ss[r0 + 1, c0 + 1, 0] - ss[r0 + 4, c0 + 1, 0])
    # channel 2, pair (a=0, b=5): cell 5 is (row 1, col 4)
    assert np.array_equal(x[:, 3328 + 2 * 300 + 4],
                          ss[r0 + 1, c0 + 1, 2] - ss[r0 + 1, c0 + 4, 2])
    sub = np.array([5, 4000, 7227])
    assert np.array_equal(F.patch_features(reg, ss, r0, c0, sub), x[:, sub])


def test_bad_input_named() -> None:
    with pytest.raises(ValueError, match="float32"):
        F.compute_channels(np.zeros((40, 40, 3), np.uint8))


def test_luv_table_matches_opencv() -> None:
    """Every entry of the y -> L table, probed through OpenCV with a grey ramp (shrink 1, so
    channel 0 is the unresized L)."""
    v = ((np.arange(1024) + 0.5) / 1024).astype(np.float32)
    img = np.repeat(np.repeat(v[None, :, None], 3, axis=2), 3, axis=0)
    ref = np.zeros((3, 1024, 13), np.float32)
    cv2.ximgproc.createRFFeatureGetter().getFeatures(img, ref, 4, 0, 1, 13, 4)
    assert np.array_equal(F.rgb2luv(img), ref[..., :3])
