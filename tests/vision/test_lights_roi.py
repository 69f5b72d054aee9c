"""The runway at night from its lights: synthetic light patterns drawn with cv2 (no simulator)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vision.geometry import polygon_iou
from vision.lights_roi import LightsRoiConfig, find_runway_lights, light_blobs
from vision.references import ReferenceBank
from vision.roi import RoiConfig, RoiDetector

W, H, HFOV = 640, 360, 60.0
LENGTH, WIDTH = 1800.0, 45.0


def _project(pts: np.ndarray, distance: float, glide_deg: float, lateral: float, roll_deg: float) -> np.ndarray:
    """Ground points (along from the threshold, right of the centreline) -> pixels of a camera
    ``distance`` m before the threshold on a ``glide_deg`` path aimed at the threshold."""
    f = (W / 2) / math.tan(math.radians(HFOV / 2))
    h = distance * math.tan(math.radians(glide_deg))
    rel = np.stack([pts[:, 0] + distance, pts[:, 1] - lateral, -h * np.ones(len(pts))], axis=1)  # fwd, right, up
    p = math.radians(glide_deg)
    fwd = rel[:, 0] * math.cos(p) - rel[:, 2] * math.sin(p)
    up = rel[:, 0] * math.sin(p) + rel[:, 2] * math.cos(p)
    u, v = f * rel[:, 1] / fwd, -f * up / fwd
    r = math.radians(roll_deg)
    ur, vr = u * math.cos(r) - v * math.sin(r), u * math.sin(r) + v * math.cos(r)
    return np.stack([W / 2 + ur, H / 2 + vr], axis=1)


def night_frame(distance: float = 900.0, glide_deg: float = 4.0, lateral: float = 0.0, roll_deg: float = 0.0,
                centreline: bool = False, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A dark BGR frame with edge, threshold, end and approach lights (and a PAPI bar), and the
    true runway polygon near-left, near-right, far-right, far-left."""
    rng = np.random.default_rng(seed)
    img = (18 + rng.normal(0, 3, (H, W, 3))).clip(0, 255).astype(np.uint8)
    proj = lambda pts: _project(np.asarray(pts, np.float64), distance, glide_deg, lateral, roll_deg)  # noqa: E731
    along = np.arange(0.0, LENGTH + 1, 60.0)
    lights = [([a, s * WIDTH / 2], (235, 235, 235)) for a in along for s in (-1, 1)]
    lights += [([0.0, c], (120, 255, 120)) for c in np.linspace(-WIDTH / 2, WIDTH / 2, 12)]  # threshold bar
    lights += [([LENGTH, c], (60, 60, 255)) for c in np.linspace(-WIDTH / 2, WIDTH / 2, 8)]  # end lights (red)
    lights += [([-a, 0.0], (240, 240, 240)) for a in np.arange(30.0, 900.0, 30.0)]  # approach centreline
    lights += [([-300.0, c], (240, 240, 240)) for c in np.linspace(-15, 15, 9)]  # crossbar
    lights += [([300.0, -WIDTH / 2 - 15 - 9 * k], (80, 80, 255)) for k in range(4)]  # PAPI
    if centreline:
        lights += [([a, 0.0], (200, 200, 200)) for a in np.arange(15.0, LENGTH, 15.0)]
    for (g, colour) in lights:
        (x, y), = proj([g])
        if 0 <= x < W and 0 <= y < H:
            cv2.circle(img, (int(round(x * 4)), int(round(y * 4))), 2, colour, -1, cv2.LINE_AA, shift=2)
    poly = proj([[0, -WIDTH / 2], [0, WIDTH / 2], [LENGTH, WIDTH / 2], [LENGTH, -WIDTH / 2]])
    return img, poly


@pytest.mark.parametrize("case", [
    {"distance": 1200.0}, {"distance": 600.0, "glide_deg": 3.0}, {"distance": 900.0, "lateral": 20.0},
    {"distance": 800.0, "roll_deg": 6.0}, {"distance": 900.0, "centreline": True},
])
def test_the_runway_quadrilateral_comes_from_the_edge_light_rows(case: dict) -> None:
    img, truth = night_frame(**case)
    res = find_runway_lights(img)
    assert res.polygon is not None, res.reason
    assert polygon_iou(res.polygon, truth) > 0.8, (res.polygon.round(1), truth.round(1))
    near_w = res.polygon[1, 0] - res.polygon[0, 0]
    assert near_w > res.polygon[2, 0] - res.polygon[3, 0] > 0  # converging up the image, left then right


def test_lights_are_found_at_1280_as_at_640() -> None:
    small, truth = night_frame(1000.0)
    big = cv2.resize(small, (2 * W, 2 * H), interpolation=cv2.INTER_LINEAR)
    res = find_runway_lights(big)
    assert res.polygon is not None, res.reason
    assert polygon_iou(res.polygon, 2 * truth + 0.5) > 0.8


def test_day_frames_and_scattered_lights_give_no_runway() -> None:
    img, _ = night_frame()
    day = cv2.add(img, np.full_like(img, 140))
    res = find_runway_lights(day)
    assert res.polygon is None and "not dark" in res.reason
    rng = np.random.default_rng(5)
    stars = np.full((H, W, 3), 15, np.uint8)
    for x, y in rng.uniform((0, 0), (W, H), (120, 2)):
        cv2.circle(stars, (int(x), int(y)), 1, (230, 230, 230), -1)
    res = find_runway_lights(stars)
    assert res.polygon is None and "no pair of converging light rows" in res.reason
    assert len(light_blobs(stars)) > 60  # the blobs were seen; they just form no runway


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="tophat_px must be an odd number"):
        LightsRoiConfig(tophat_px=6)
    with pytest.raises(ValueError, match="min_row_points must be >= 3"):
        LightsRoiConfig(min_row_points=2)


def test_roi_detector_falls_back_on_the_lights_only_when_asked() -> None:
    from vision_synth import reference_frames

    refs = reference_frames()[:3]
    bank = ReferenceBank.build([f.image for f in refs], [f.polygon for f in refs], detector="orb")
    img, truth = night_frame(900.0)
    plain = RoiDetector(bank).detect(img)
    assert plain.roi is None
    res = RoiDetector(bank, RoiConfig(lights=True)).detect(img)
    assert res.roi is not None, res.reason
    assert res.roi.reference == -1 and res.roi.homography is None and res.roi.inliers >= 10
    assert res.reason.startswith("ok (runway lights") and "lights" in res.timings_ms
    assert polygon_iou(res.roi.polygon, truth) > 0.8
