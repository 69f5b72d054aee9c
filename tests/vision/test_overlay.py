"""The Figure 4 overlay: RoI box, Hough lines red, merged blue, Kalman green, on a copy."""

from __future__ import annotations

import numpy as np
import pytest

from vision.geometry import line_from_points
from vision.overlay import COLOURS, draw_overlay
from vision.types import Detection, HoughLine, Roi, Sideline, Status


def _det() -> Detection:
    poly = np.array([[100, 300], [300, 300], [230, 100], [170, 100]], float)
    hough = line_from_points(np.array([110.0, 300]), np.array([175.0, 100]))
    merged = line_from_points(np.array([290.0, 300]), np.array([225.0, 100]))
    kal = line_from_points(np.array([400.0, 350]), np.array([400.0, 10]))
    return Detection(3, Status.TRACKING, 0.8, roi=Roi(poly, (90, 90, 220, 220)), left=Sideline(kal),
                     measured_right=merged, hough=(HoughLine(hough, 50, -1),), lateral_offset_m=1.2,
                     heading_error_deg=-0.4)


def _has(img: np.ndarray, colour: tuple[int, int, int], pts: list[tuple[int, int]]) -> bool:
    """Each point has, within 1 px, a pixel of that colour (anti-aliased: within 40 levels)."""
    c = np.array(colour, int)
    return all(np.abs(img[v - 1:v + 2, u - 1:u + 2].astype(int) - c).max(axis=2).min() <= 40 for u, v in pts)


def test_colours_where_the_lines_are_and_the_frame_untouched() -> None:
    frame = np.full((360, 640, 3), 60, np.uint8)
    before = frame.copy()
    out = draw_overlay(frame, _det(), text=False)
    np.testing.assert_array_equal(frame, before)  # drawn on a copy
    assert out.shape == frame.shape and out.dtype == np.uint8
    assert _has(out, COLOURS["kalman"], [(400, 50), (400, 200), (400, 340)])
    assert _has(out, COLOURS["merged"], [(257, 200)])
    assert _has(out, COLOURS["hough"], [(142, 200)])
    assert _has(out, COLOURS["roi"], [(90, 200), (200, 90)])
    assert tuple(out[200, 500]) == (60, 60, 60)  # nothing drawn elsewhere


def test_grey_frames_and_text() -> None:
    out = draw_overlay(np.zeros((360, 640), np.uint8), _det(), text=True)
    assert out.shape == (360, 640, 3) and out[5:25, 8:300].max() == 255  # the status line
    with pytest.raises(ValueError, match="uint8"):
        draw_overlay(np.zeros((10, 10), np.float32), _det())
