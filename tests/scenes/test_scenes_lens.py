"""Lens models: agreement with OpenCV, round trips, validation, and a rendered fisheye frame whose
runway sidelines the vision's own undistortion (vision.lens) straightens to within a pixel."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from scenes import lens
from scenes.geometry import approach_pose, project_points
from scenes.truth import runway_truth
from scenes.types import CameraIntrinsics, CameraModel, SurfaceId
from vision import lens as vision_lens
from vision.types import Intrinsics

BROWN = (-0.21, 0.05, 0.0012, -0.0008, -0.004)
FISHEYE = (-0.02, 0.004, -0.001, 0.0002)


def _grid(half: float, n: int = 21) -> np.ndarray:
    g = np.linspace(-half, half, n)
    return np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)


def test_brown_matches_opencv_project_points() -> None:
    xy = _grid(0.8)
    xyz = np.column_stack([xy, np.ones(len(xy))])
    ref, _ = cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), np.eye(3), np.array(BROWN))
    np.testing.assert_allclose(lens.distort(xy, "brown", BROWN), ref.reshape(-1, 2), atol=1e-12)
    np.testing.assert_allclose(lens.undistort(lens.distort(xy, "brown", BROWN), "brown", BROWN), xy, atol=1e-9)


def test_fisheye_matches_opencv_fisheye() -> None:
    xy = _grid(2.5)  # up to 74° off the axis at the corners
    ref = cv2.fisheye.distortPoints(xy.reshape(-1, 1, 2), np.eye(3), np.array(FISHEYE)).reshape(-1, 2)
    np.testing.assert_allclose(lens.distort(xy, "fisheye", FISHEYE), ref, atol=1e-10)
    np.testing.assert_allclose(lens.undistort(ref, "fisheye", FISHEYE), xy, atol=1e-9)


def test_intrinsics_infer_and_validate_the_model() -> None:
    assert CameraIntrinsics.from_fov(640, 480, 60).model == "pinhole"
    assert CameraIntrinsics.from_fov(640, 480, 60, -0.1).model == "brown"
    fish = CameraIntrinsics.from_fov(640, 480, 140, *FISHEYE[:2], k3=FISHEYE[2], k4=FISHEYE[3], model="fisheye")
    assert fish.distorted and fish.dist_coeffs.shape == (4,)
    assert fish.hfov_deg == pytest.approx(140.0)
    with pytest.raises(ValueError, match="tangential"):
        CameraIntrinsics(640, 480, 300, 300, 320, 240, p1=0.01, model="fisheye")
    with pytest.raises(ValueError, match="k4 is a fisheye coefficient"):
        CameraIntrinsics(640, 480, 300, 300, 320, 240, k4=0.01)
    with pytest.raises(ValueError, match="lens model must be"):
        CameraIntrinsics(640, 480, 300, 300, 320, 240, model="equirect")
    with pytest.raises(ValueError, match="no distortion coefficients"):
        CameraIntrinsics(640, 480, 300, 300, 320, 240, k1=0.1, model="pinhole")


def test_too_wide_a_fisheye_is_refused_with_its_field(renderer, egfd) -> None:
    intr = CameraIntrinsics.from_fov(320, 240, 178, model="fisheye")
    with pytest.raises(ValueError, match="off the axis"):
        renderer.draw(egfd, approach_pose(egfd.runway, 1500.0), intr)


def _vision_intrinsics(intr: CameraIntrinsics) -> Intrinsics:
    return Intrinsics(intr.K, intr.dist_coeffs, intr.width, intr.height, intr.model)


def test_scenes_projection_equals_the_vision_lens(egfd) -> None:
    """Truth projected through the fisheye = the pinhole projection distorted by vision.lens."""
    intr = CameraIntrinsics.from_fov(320, 240, 130, *FISHEYE[:2], k3=FISHEYE[2], k4=FISHEYE[3], model="fisheye")
    pinhole = CameraIntrinsics(intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)
    pose = approach_pose(egfd.runway, 600.0)
    pts = egfd.runway.to_enu(np.linspace(0, 2000, 40), np.linspace(-23, 23, 40))
    fish_uv, _ = project_points(pts, pose, intr)
    pin_uv, _ = project_points(pts, pose, pinhole)
    np.testing.assert_allclose(vision_lens.distort_points(pin_uv, _vision_intrinsics(intr)), fish_uv, atol=1e-6)


def _edge_points(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right boundary points (u between pixel centres, v) of the runway in the id buffer,
    from rows where the runway lies well inside the image and away from its ends."""
    runway = (ids == SurfaceId.RUNWAY) | (ids == SurfaceId.MARKING)
    rows = np.flatnonzero(runway.sum(axis=1) >= 4)
    rows = rows[(rows > rows.min() + 4) & (rows < rows.max() - 4)]
    left, right = [], []
    for v in rows:
        cols = np.flatnonzero(runway[v])
        if cols[0] > 1 and cols[-1] < ids.shape[1] - 2:
            left.append((cols[0] - 0.5, v))
            right.append((cols[-1] + 0.5, v))
    return np.array(left, float), np.array(right, float)


def _line_residual(pts: np.ndarray) -> float:
    """Largest distance (px) of the points from their total-least-squares line."""
    c = pts - pts.mean(axis=0)
    normal = np.linalg.svd(c)[2][-1]
    return float(np.abs(c @ normal).max())


def test_rendered_fisheye_sidelines_straighten_under_vision_undistortion(renderer, egfd) -> None:
    """A 320×240 fisheye (115° across) 28 m over the runway, 300 m past the threshold, looking 20°
    down and 20° left of it (so both sidelines run through the curved part of the view): in the id
    buffer they are curves, and undistorted by vision.lens with the same intrinsics they are
    straight within a pixel."""
    intr = CameraIntrinsics.from_fov(320, 240, 115, *FISHEYE[:2], k3=FISHEYE[2], k4=FISHEYE[3], model="fisheye")
    pose = approach_pose(egfd.runway, -300.0, glide_deg=4.0, aim_along_m=700.0, pitch_deg=-20.0, yaw_offset_deg=-20.0)
    frame = renderer.draw(egfd, pose, intr, model=CameraModel(mount="belly"), ids=True)
    assert frame.rgb.shape == (240, 320, 3) and frame.ids.shape == (240, 320)
    left, right = _edge_points(frame.ids)
    assert len(left) >= 30 and len(right) >= 30, "the runway must fill enough rows to test straightness"
    vi = _vision_intrinsics(intr)
    assert max(_line_residual(left), _line_residual(right)) > 3.0  # curved in the fisheye image: the test has teeth
    for side in (left, right):
        # a boundary read off the id buffer is quantised to ±0.5 px (twice: canvas, then the
        # nearest-neighbour remap); straight means within a pixel, a rare row at most 1.5 px off
        err = _straight_residual_px(side, vi)
        assert float(np.sqrt(np.mean(err**2))) < 0.5
        assert float(np.percentile(err, 95)) < 1.0 and float(err.max()) < 1.5
    truth = runway_truth(egfd.runway, pose, intr, CameraModel(mount="belly"))
    for curve, side in ((truth.left_sideline_curve_px, left), (truth.right_sideline_curve_px, right)):
        assert curve is not None and len(curve) > 10
        straight = vision_lens.undistort_points(curve, vi)
        assert _line_residual(straight) < 1e-3  # the truth curve is exactly a line's image
        # the rendered boundary lies on the truth curve (within a pixel)
        d = np.min(np.linalg.norm(side[:, None, :] - _densify(curve)[None], axis=-1), axis=1)
        assert float(np.percentile(d, 95)) < 1.0
    assert 0.0 < truth.visible_fraction < 1.0


def _straight_residual_px(side: np.ndarray, vi: Intrinsics) -> np.ndarray:
    """Fit a line to the undistorted points; the distances (N,), in the camera's own (distorted)
    pixels, from each point to the image of its foot on that line (undistortion stretches the
    edge of a wide lens, so residuals are judged where the pixels are)."""
    und = vision_lens.undistort_points(side, vi)
    mean = und.mean(axis=0)
    direction = np.linalg.svd(und - mean)[2][0]
    foot = mean + ((und - mean) @ direction)[:, None] * direction
    back = vision_lens.distort_points(foot, vi)
    return np.linalg.norm(back - side, axis=1)


def _densify(curve: np.ndarray, per_segment: int = 20) -> np.ndarray:
    t = np.linspace(0, 1, per_segment, endpoint=False)[:, None]
    segs = [a + t * (b - a) for a, b in zip(curve[:-1], curve[1:], strict=True)]
    return np.concatenate([*segs, curve[-1:]])
