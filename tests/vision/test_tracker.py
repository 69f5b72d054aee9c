"""CSRT tracking of the runway RoI between re-detections."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from vision_synth import Approach, render

from vision.geometry import line_from_points, polygon_bbox
from vision.tracker import RoiTracker, TrackerConfig, anchored_polygon, csrt_params
from vision.types import Roi


def _shifted(img: np.ndarray, dx: float, dy: float) -> np.ndarray:
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(img, m, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def test_csrt_follows_a_moving_roi() -> None:
    f = render(Approach(distance_m=500, lateral_m=5), 640, 360)
    roi = Roi(f.polygon, polygon_bbox(f.polygon, 640, 360))
    tr = RoiTracker(TrackerConfig(redetect_every=100))
    tr.init(f.image, roi)
    errors = []
    for k in range(1, 16):  # the runway drifts 3 px right and 1.5 px down per frame
        dx, dy = 3.0 * k, 1.5 * k
        moved = tr.update(_shifted(f.image, dx, dy))
        assert moved is not None, f"lost at frame {k}"
        errors.append(np.abs(moved.polygon.mean(axis=0) - (f.polygon.mean(axis=0) + [dx, dy])).max())
    assert max(errors) < 4.0, errors  # px, after 45 px of motion
    assert tr.frames_since_detection == 15 and not tr.needs_redetection


def test_redetection_due_every_k_frames_and_after_failure() -> None:
    f = render(Approach(distance_m=500), 640, 360)
    roi = Roi(f.polygon, polygon_bbox(f.polygon, 640, 360))
    tr = RoiTracker(TrackerConfig(redetect_every=3))
    assert tr.needs_redetection  # never initialised
    tr.init(f.image, roi)
    due = []
    for _ in range(3):
        tr.update(f.image)
        due.append(tr.needs_redetection)
    assert due == [False, False, True]
    tr.init(f.image, roi)
    assert not tr.needs_redetection
    # a frame where the runway has vanished (uniform grey): CSRT reports failure or the box jumps
    blank = np.full_like(f.image, 120)
    results = [tr.update(blank) for _ in range(5)]
    assert any(r is None for r in results) and tr.needs_redetection


def test_update_before_init_and_bad_params() -> None:
    with pytest.raises(RuntimeError, match="before init"):
        RoiTracker().update(np.zeros((360, 640, 3), np.uint8))
    with pytest.raises(ValueError, match="unknown CSRT parameter 'use_segmentaton'"):
        TrackerConfig(csrt={"use_segmentaton": False})
    with pytest.raises(ValueError, match="redetect_every"):
        TrackerConfig(redetect_every=0)
    assert csrt_params({"number_of_scales": 5}).number_of_scales == 5


@pytest.mark.parametrize("distance_m", [1400.0, 500.0])  # boxes of 720 and 2548 px²
def test_small_box_tracked_at_a_raised_scale_and_followed(distance_m: float) -> None:
    """A far runway's box is tracked on a larger copy of the frame (CSRT's cost and cell size
    depend on the box area at the tracker's scale); a near one at the configured scale. Both are
    followed as the runway drifts."""
    f = render(Approach(distance_m=distance_m), 640, 360)
    roi = Roi(f.polygon, polygon_bbox(f.polygon, 640, 360))
    cfg = TrackerConfig(redetect_every=100)
    tr = RoiTracker(cfg)
    tr.init(f.image, roi)
    x, y, w, h = roi.bbox
    if w * h * cfg.scale**2 > 400:
        assert tr.scale == cfg.scale
    else:
        assert cfg.scale < tr.scale <= 1.0
        assert tr.scale == 1.0 or w * h * tr.scale**2 == pytest.approx(cfg.min_box_area_px)
    for k in range(1, 9):
        moved = tr.update(_shifted(f.image, 1.0 * k, 0.5 * k))
        assert moved is not None, f"lost at frame {k}"
        err = np.abs(moved.polygon.mean(axis=0) - (f.polygon.mean(axis=0) + [1.0 * k, 0.5 * k])).max()
        assert err < 3.0, (k, err)
    with pytest.raises(ValueError, match="min_box_area_px"):
        TrackerConfig(min_box_area_px=-1.0)


# A runway's sidelines over rows 100 (far) to 300 (near): left from (200, 300) to (300, 100), right
# from (440, 300) to (340, 100).
LEFT = line_from_points(np.array([200.0, 300.0]), np.array([300.0, 100.0]))
RIGHT = line_from_points(np.array([440.0, 300.0]), np.array([340.0, 100.0]))


def _poly(x0: float, x1: float, y_far: float = 100.0, y_near: float = 300.0) -> np.ndarray:
    return np.array([[x0, y_near], [x1, y_near], [x1, y_far], [x0, y_far]])


def test_anchored_polygon_leaves_a_polygon_on_the_runway_alone() -> None:
    assert anchored_polygon(_poly(200, 440), LEFT, RIGHT, 0.6) is None
    assert anchored_polygon(_poly(260, 440), LEFT, RIGHT, 0.6) is None  # 180 of 240 px: 75 %


def test_anchored_polygon_gives_the_runway_when_the_box_slid_off_it() -> None:
    # slid right onto a turn pad: covers 340..440 of the runway's 200..440 (42 %)
    quad = anchored_polygon(_poly(340, 520), LEFT, RIGHT, 0.6)
    assert quad is not None
    np.testing.assert_allclose(quad, [[200, 300], [440, 300], [340, 100], [300, 100]], atol=1e-9)
    # off the runway entirely
    assert anchored_polygon(_poly(500, 600), LEFT, RIGHT, 0.6) is not None
    # 0 never re-seats
    assert anchored_polygon(_poly(500, 600), LEFT, RIGHT, 0.0) is None


def test_anchored_polygon_refuses_a_prediction_that_is_no_runway() -> None:
    assert anchored_polygon(_poly(500, 600), RIGHT, LEFT, 0.6) is None  # sides swapped: crossed
    flat = line_from_points(np.array([0.0, 200.0]), np.array([600.0, 201.0]))
    assert anchored_polygon(_poly(500, 600), flat, RIGHT, 0.6) is None
    assert anchored_polygon(_poly(500, 600, 200.0, 201.0), LEFT, RIGHT, 0.6) is None  # a sliver


def test_reanchor_keeps_the_redetection_schedule() -> None:
    f = render(Approach(distance_m=500), 640, 360)
    roi = Roi(f.polygon, polygon_bbox(f.polygon, 640, 360))
    tr = RoiTracker(TrackerConfig(redetect_every=5))
    tr.init(f.image, roi)
    for _ in range(3):
        tr.update(f.image)
    tr.reanchor(f.image, roi)
    assert tr.frames_since_detection == 3 and tr.active
    tr.update(f.image)
    tr.update(f.image)
    assert tr.needs_redetection


def test_a_box_csrt_cannot_take_leaves_the_tracker_inactive_instead_of_raising() -> None:
    """CSRT asserts on windows a very elongated box gives (cv2.error from init): the tracker is then
    inactive and asks for a re-detection; the pipeline never sees the exception."""
    f = render(Approach(distance_m=500), 640, 360)
    tr = RoiTracker(TrackerConfig(redetect_every=3, max_aspect=1000.0))  # no widening (see the next test)
    box = (20, 200, 600, 20)  # aspect 30
    poly = np.array([[20.0, 220.0], [620.0, 220.0], [620.0, 200.0], [20.0, 200.0]])
    with pytest.raises(cv2.error):  # what the tracker guards against
        small = cv2.resize(f.image, (320, 180))  # the tracker's scale 0.5
        cv2.TrackerCSRT.create(csrt_params(TrackerConfig().csrt)).init(small, (10, 100, 300, 10))
    tr.init(f.image, Roi(poly, box))
    assert not tr.active and tr.needs_redetection
    tr.init(f.image, Roi(f.polygon, polygon_bbox(f.polygon, 640, 360)))  # a runway box still works after it
    assert tr.active and tr.update(f.image) is not None


def test_an_elongated_box_is_tracked_widened_and_carries_its_polygon() -> None:
    """A box more elongated than ``max_aspect`` (CSRT asserts on such boxes) is tracked as a box
    widened across its long axis; the polygon inside it moves with it."""
    from vision.tracker import _csrt_box

    assert _csrt_box((10.0, 100.0, 300.0, 10.0), 320, 180, 8.0) == (10, 86, 300, 38)
    assert _csrt_box((10.0, 170.0, 300.0, 10.0), 320, 180, 8.0) == (10, 142, 300, 38)  # kept in the frame
    assert _csrt_box((10.0, 100.0, 60.0, 10.0), 320, 180, 8.0) == (10, 100, 60, 10)  # unchanged
    a = render(Approach(distance_m=500), 640, 360)
    b = render(Approach(distance_m=500, lateral_m=3.0), 640, 360)
    # a thin strip over the runway's near part: 12 rows, ~200 px wide
    y0 = float(a.polygon[:, 1].max()) - 14
    poly = np.array([[220.0, y0 + 12], [420.0, y0 + 12], [420.0, y0], [220.0, y0]])
    tr = RoiTracker(TrackerConfig(redetect_every=10))
    tr.init(a.image, Roi(poly, polygon_bbox(poly, 640, 360)))
    assert tr.active
    moved = tr.update(b.image)
    assert moved is not None
    shift = b.polygon[:, 0].mean() - a.polygon[:, 0].mean()
    assert abs((moved.polygon[:, 0].mean() - poly[:, 0].mean()) - shift) < 4.0
