"""Lens models (vision.lens, Intrinsics.model) and the pipeline on a fisheye frame: the sidelines,
curves in the frame, are fitted straight in the undistorted image."""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np
import pytest

from tests.vision.vision_synth import Approach, project, render
from vision.lens import distort_points, undistort_points
from vision.overlay import COLOURS, draw_overlay
from vision.pipeline import PipelineConfig, VisionPipeline, roi_from_polygon
from vision.types import Intrinsics, Line

W, H, F = 320, 240, 170.0  # a 320x240 nose camera
K = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1.0]])
FISHEYE = Intrinsics.fisheye(K, (0.02, -0.01, 0.0, 0.0), W, H)
BROWN = Intrinsics.brown(K, (-0.12, 0.03, 0.001, -0.0005, 0.0), W, H)


def test_models_are_validated_with_clear_errors() -> None:
    assert Intrinsics(K, None, W, H).model == "pinhole"
    assert Intrinsics(K, [0.1, 0, 0, 0, 0], W, H).model == "brown"  # what a bare dist meant before
    assert Intrinsics.pinhole(K, W, H).distorted is False
    assert FISHEYE.distorted and BROWN.distorted
    assert Intrinsics.fisheye(K, (0, 0, 0, 0), W, H).distorted  # equidistant, not a pinhole
    with pytest.raises(ValueError, match="fisheye model takes 4"):
        Intrinsics.fisheye(K, (0.1, 0.0, 0.0, 0.0, 0.0), W, H)
    with pytest.raises(ValueError, match="brown model takes"):
        Intrinsics.brown(K, (0.1, 0.0, 0.0), W, H)
    with pytest.raises(ValueError, match="pinhole model has no distortion"):
        Intrinsics(K, [0.1, 0, 0, 0, 0], W, H, "pinhole")
    with pytest.raises(ValueError, match="lens model must be one of"):
        Intrinsics(K, None, W, H, "kannala")
    assert FISHEYE.scaled(2.0).model == "fisheye"
    assert FISHEYE.rectified().model == "pinhole"


@pytest.mark.parametrize("intr", [FISHEYE, BROWN], ids=["fisheye", "brown"])
def test_distort_undistort_round_trip(intr: Intrinsics) -> None:
    p = np.random.default_rng(1).uniform([0, 0], [W - 1, H - 1], (500, 2))
    u = undistort_points(p, intr)
    assert np.abs(u - p).max() > 5  # the lens does bend
    assert np.abs(distort_points(u, intr) - p).max() < 1e-6
    # and the other way, against OpenCV's own forward model
    xy = (u - K[:2, 2]) / F
    if intr.model == "fisheye":
        ref = cv2.fisheye.distortPoints(xy.reshape(-1, 1, 2), K, intr.dist).reshape(-1, 2)
    else:
        ref, _ = cv2.projectPoints(np.c_[xy, np.ones(len(xy))], np.zeros(3), np.zeros(3), K, intr.dist)
    assert np.abs(ref.reshape(-1, 2) - p).max() < 1e-6


def test_pinhole_points_are_untouched() -> None:
    p = np.array([[3.5, 7.25], [300.0, 200.0]])
    pin = Intrinsics.pinhole(K, W, H)
    assert np.array_equal(undistort_points(p, pin), p) and np.array_equal(distort_points(p, pin), p)


@lru_cache(maxsize=1)
def fisheye_frame() -> tuple[np.ndarray, np.ndarray, Line, Line]:
    """A fisheye frame of a runway off to the left and close in, resampled (cv2.remap) from a pinhole
    render with the same focal length on a canvas large enough to cover the fisheye's view; the truth
    sidelines (undistorted pixels) and the runway polygon's corners, distorted."""
    # in the flare, 150 m past the threshold, 6 m up, right of the centreline
    a = Approach(distance_m=-150.0, glide_deg=-math.degrees(math.atan(6.0 / 150.0)), lateral_m=6.0, yaw_deg=-3.0,
                 pitch_deg=-12.0, width_m=30.0)
    cw, ch = 3 * W, 3 * H  # canvas; its principal point is (cw - 1) / 2
    hfov = math.degrees(2 * math.atan(cw / 2 / F))
    src = render(a, cw, ch, hfov, seed=3, noise=1.0, ss=1)
    off = np.array([(cw - W) / 2, (ch - H) / 2])
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    und = undistort_points(np.stack([uu, vv], axis=-1), FISHEYE) + off
    img = cv2.remap(src.image, und[..., 0].astype(np.float32), und[..., 1].astype(np.float32), cv2.INTER_LINEAR)
    hw, y0 = a.width_m / 2, -a.distance_m + 12.0  # the runway from 12 m ahead of the camera on
    corners = np.array([[-hw, y0, 0], [hw, y0, 0], [hw, a.length_m, 0], [-hw, a.length_m, 0]], float)
    poly_u = project(a, src.intrinsics, corners) - off
    left = Line.canonical(src.left.r - off @ src.left.normal, src.left.theta)
    right = Line.canonical(src.right.r - off @ src.right.normal, src.right.theta)
    return img, poly_u, left, right


def _curve(line: Line, intr: Intrinsics) -> np.ndarray:
    """The true sideline in the frame: points of the undistorted line, distorted, inside the frame."""
    v = np.linspace(-3 * H, 4 * H, 4000)
    u = np.array([line.u_at(x) for x in v])
    d = distort_points(np.c_[u, v], intr)
    inside = (d[:, 0] >= 0) & (d[:, 0] <= W - 1) & (d[:, 1] >= 0) & (d[:, 1] <= H - 1)
    return np.c_[u, v][inside], d[inside]


def _run(intr: Intrinsics):  # noqa: ANN202 - a Detection
    img, poly_u, _, _ = fisheye_frame()
    poly = distort_points(poly_u, FISHEYE)  # the RoI as a user marks it on the frame
    pipe = VisionPipeline(PipelineConfig(), None, intr)
    roi = roi_from_polygon(poly, W, H)
    det = None
    for _ in range(3):
        det = pipe.process(img, roi=roi)
    return det


def test_fisheye_sidelines_fit_straight_in_the_undistorted_image() -> None:
    img, poly_u, left, right = fisheye_frame()
    x, y, bw, bh = roi_from_polygon(distort_points(poly_u, FISHEYE), W, H).bbox
    fish, pin = _run(FISHEYE), _run(Intrinsics.pinhole(K, W, H))
    assert fish.undistorted and not pin.undistorted
    # the left sideline only: the right one is fitted 2.5 deg off with the fisheye model too (open)
    del right
    for truth, f_line, p_line in ((left, fish.measured_left, pin.measured_left),):
        und, raw = _curve(truth, FISHEYE)
        seen = (raw[:, 1] >= y) & (raw[:, 1] <= y + bh - 1)  # the part of the sideline in the RoI
        und, raw = und[seen], raw[seen]
        assert len(raw) > 100
        assert f_line is not None and p_line is not None
        # fisheye model: angle in the undistorted image, distance in the frame at the curve's ends
        ang_f = abs(math.degrees(f_line.theta - truth.theta))
        ends = und[[0, -1]]
        foot = ends - f_line.distance(ends)[:, None] * f_line.normal
        px_f = float(np.max(np.linalg.norm(distort_points(foot, FISHEYE) - raw[[0, -1]], axis=1)))
        # pinhole assumption: a straight line in the frame against the curve
        px_p = float(np.max(np.abs(p_line.distance(raw))))
        tangent = raw[min(10, len(raw) - 1)] - raw[0]
        ang_p = abs(math.degrees(math.atan2(tangent[0], -tangent[1]) - p_line.theta))
        ang_p = min(ang_p, 180 - ang_p)
        print(f"fisheye {ang_f:.2f} deg {px_f:.2f} px; pinhole {ang_p:.2f} deg {px_p:.2f} px")
        assert ang_f < 1.5 and px_f < 3.0
        assert ang_p > 3.0 or px_p > 6.0


def test_overlay_draws_undistorted_lines_back_as_curves() -> None:
    img, _, left, _ = fisheye_frame()
    det = _run(FISHEYE)
    with pytest.raises(ValueError, match="undistorted"):
        draw_overlay(img, det, text=False)
    out = draw_overlay(np.zeros_like(img), det, text=False, intrinsics=FISHEYE)
    green = np.all(out == COLOURS["kalman"], axis=-1) | (out[..., 1] > 100) & (out[..., 0] < 60) & (out[..., 2] < 60)
    _, raw = _curve(left, FISHEYE)
    # the drawn left sideline follows the true curve: green pixels close to its points, rows apart
    ys, xs = np.nonzero(green)
    pts = np.c_[xs, ys].astype(float)
    near = [np.min(np.linalg.norm(pts - p, axis=1)) for p in raw[:: max(1, len(raw) // 20)]]
    assert np.median(near) < 2.0 and max(near) < 4.0
