"""vision.hough: the same lines, votes and order as cv2.HoughLinesWithAccumulator, bit for bit."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vision.hough import HAVE_NUMBA, hough_lines_with_accumulator


def _edge_maps() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    maps = []
    for _ in range(40):
        h, w = (int(x) for x in rng.integers(20, 240, size=2))
        e = np.zeros((h, w), np.uint8)
        for _ in range(int(rng.integers(1, 10))):  # sidelines, paint, field edges
            p = rng.integers(0, [w, h], size=(2, 2))
            cv2.line(e, (int(p[0, 0]), int(p[0, 1])), (int(p[1, 0]), int(p[1, 1])), 255, 1)
        e[rng.random((h, w)) < 0.03 * rng.random()] = 255  # clutter
        maps.append(e)
    maps.append(np.zeros((50, 60), np.uint8))  # no edge at all
    # every pixel set: the corners vote at the extreme bins of each angle (the per-angle bin range
    # the accumulation sums over must reach them)
    maps.append(np.full((37, 53), 255, np.uint8))
    return maps


@pytest.mark.parametrize(("rho", "theta_deg"), [(1.0, 0.5), (1.0, 1.0), (1.0, 0.25)])
def test_same_array_as_opencv(rho, theta_deg):
    for e in _edge_maps():
        for thr in (10, 30, 60):
            want = cv2.HoughLinesWithAccumulator(e, rho, math.radians(theta_deg), thr)
            got = hough_lines_with_accumulator(e, rho, math.radians(theta_deg), thr)
            if want is None:
                assert got is None or got.size == 0
                continue
            assert got.dtype == want.dtype and got.shape == want.shape, (e.shape, thr)
            assert got.tobytes() == want.tobytes(), (e.shape, thr)


def test_two_lines_found_strongest_first():
    e = np.zeros((120, 100), np.uint8)
    cv2.line(e, (20, 110), (30, 10), 255, 1)  # 101 px
    cv2.line(e, (80, 110), (70, 50), 255, 1)  # 61 px
    out = hough_lines_with_accumulator(e, 1.0, math.radians(0.5), 40)
    assert out is not None and out.shape[1] == 3 and len(out) >= 2
    assert np.all(np.diff(out[:, 2]) <= 0)  # votes never increase down the list
    # the long line is first: its normal is atan(10 / 100) from the u axis, and its peak holds most
    # of its 101 pixels (the rest fall in the neighbouring 1-px rho bins)
    assert abs(out[0, 1] - math.atan2(10, 100)) < math.radians(1.0) and out[0, 2] >= 80


@pytest.mark.skipif(not HAVE_NUMBA, reason="the numba path is what is compared")
def test_non_uint8_input_goes_to_opencv_and_fails_there():
    with pytest.raises(cv2.error):
        hough_lines_with_accumulator(np.zeros((10, 10), np.float32), 1.0, math.radians(0.5), 5)
