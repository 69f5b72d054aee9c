"""Sub-pixel sidelines (vision.subpixel): a small runway at 320x240 keeps its angle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_synth import SMALL_RUNWAY_POSES, Approach, Look, render

from vision.edges import Crop, EdgeConfig, EdgeDetector, crop_roi
from vision.geometry import line_from_points, polygon_bbox
from vision.lines import LinesConfig, find_sidelines
from vision.subpixel import across_gradient, refit_line
from vision.types import Line, Roi

# A strip edged by the grass alone (no side stripes: the edge is one grey-level step), 320x240.
PLAIN = Look(side_stripes=False)
SMALL = SMALL_RUNWAY_POSES
HOUGH = LinesConfig(refine_band_px=0.0)  # Hough lines merged, no fit to the pixels
EDGE_FIT = LinesConfig()  # the default: Huber fit to the binary edge pixels
SUBPIXEL = LinesConfig(subpixel=True)


def _angle_errors_deg(a: Approach, cfg: LinesConfig) -> tuple[float, float, float]:
    """(left, right) |angle error| (deg) with the RoI given (the paper's protocol), and the width (px)."""
    f = render(a, 320, 240, look=PLAIN)
    roi = Roi(f.polygon, polygon_bbox(f.polygon, 320, 240))
    ecfg = EdgeConfig()
    crop = crop_roi(f.image, roi, ecfg)
    m = find_sidelines(EdgeDetector(ecfg).detect(crop.image, crop.polygon), crop, roi, cfg)
    assert m.left is not None and m.right is not None
    return (abs(math.degrees(m.left.theta - f.left.theta)), abs(math.degrees(m.right.theta - f.right.theta)),
            float(f.polygon[1, 0] - f.polygon[0, 0]))


def test_an_18_m_strip_loses_its_angle_to_quantisation_without_the_refit() -> None:
    # 10 px wide at the threshold: Hough's cells and the whole-pixel edge map cost degrees
    a = SMALL[3]
    hough, edge_fit, sub = (_angle_errors_deg(a, c) for c in (HOUGH, EDGE_FIT, SUBPIXEL))
    assert 8 < hough[2] < 20
    assert max(hough[:2]) > 1.5
    assert max(edge_fit[:2]) > 1.0
    assert max(sub[:2]) < 1.0


@pytest.mark.parametrize("a", SMALL, ids=[f"{a.distance_m:.0f}m-{a.width_m:.0f}m" for a in SMALL])
def test_small_runways_keep_their_angle_with_the_refit(a: Approach) -> None:
    left, right, width = _angle_errors_deg(a, SUBPIXEL)
    assert 8 < width < 20  # a small runway: 10-18 px wide at the threshold
    assert left < 1.0 and right < 1.0


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="subpixel_band_px"):
        LinesConfig(subpixel_band_px=0.0)
    with pytest.raises(ValueError, match="subpixel_iterations"):
        LinesConfig(subpixel_iterations=0)
    with pytest.raises(ValueError, match="subpixel_max_move_px"):
        LinesConfig(subpixel_max_move_px=0.0)


# --- the refit on a drawn profile: a right sideline (outside towards +u) with a painted stripe ---

def _striped_edge(grass: float, stripe_px: float = 2.5, slope: float = 0.1, rows: int = 80,
                  pad_rows: tuple[int, int] | None = None, pad_shift: float = 0.0) -> tuple[np.ndarray, float, float]:
    """``(rows, 60)`` grey image of asphalt (80) | white stripe (220) | surroundings (``grass``), the
    outer edge at u = 30 + slope * v, area-sampled (16 samples across each pixel). Rows in
    ``pad_rows`` have the whole edge shifted by ``pad_shift`` px (a blast pad, a taxiway)."""
    sub = (np.arange(60 * 16) + 0.5) / 16 - 0.5  # sample positions, pixel centres at integers
    img = np.empty((rows, 60), np.float32)
    for v in range(rows):
        e = 30.0 + slope * v
        if pad_rows is not None and pad_rows[0] <= v < pad_rows[1]:
            e += pad_shift
        prof = np.where(sub < e - stripe_px, 80.0, np.where(sub < e, 220.0, grass))
        img[v] = prof.reshape(60, 16).mean(axis=1)
    return img, 30.0, slope


def _refit(img: np.ndarray, line: Line, **kw) -> Line:
    crop = Crop(np.dstack([img] * 3).astype(np.uint8), (0.0, 0.0), 1.0, np.zeros((4, 2)))
    return refit_line(across_gradient(crop.image), crop, line, 3.0, 0.0, img.shape[0] - 1.0, 1.0, **kw)


def _line(a: float, b: float, rows: int = 80) -> Line:
    return line_from_points(np.array([a, 0.0]), np.array([a + b * (rows - 1), rows - 1.0]))


@pytest.mark.parametrize("grass", [40.0, 150.0], ids=["surroundings-darker", "surroundings-brighter"])
def test_the_refit_takes_the_outer_edge_of_a_striped_band_whatever_its_polarity(grass: float) -> None:
    # the input line a pixel inside the edge, towards the inner (paint to asphalt) step, as an
    # edge-pixel fit drawn to the stronger step can be: the refit moves out to the runway's edge,
    # the outer one, for either sign of it
    img, a, b = _striped_edge(grass)
    got = _refit(img, _line(a - 1.0, b), max_move_px=1.5)
    for v in (0.0, 79.0):
        assert abs(got.u_at(v) - (a + b * v)) < 0.25


def test_a_refit_moving_the_line_beyond_max_move_px_is_refused() -> None:
    img, a, b = _striped_edge(40.0)
    start = _line(a - 1.0, b)
    assert _refit(img, start) == start  # the default 0.5 px: a whole pixel is no quantisation error


def test_rows_of_another_edge_do_not_tilt_the_refit() -> None:
    # a third of the rows (near the camera) hold an edge 2 px further out; the input line is
    # tilted by 0.4 px end to end: the refit keeps to the edge of the other two thirds
    img, a, b = _striped_edge(40.0, pad_rows=(55, 80), pad_shift=2.0)
    got = _refit(img, _line(a - 0.2, b + 0.4 / 79))
    for v in (0.0, 54.0):
        assert abs(got.u_at(v) - (a + b * v)) < 0.15


def test_a_band_without_one_edge_is_refused() -> None:
    rng = np.random.default_rng(0)
    img = (100 + 30 * rng.standard_normal((80, 60))).astype(np.float32)  # texture, no edge
    start = _line(30.0, 0.1)
    assert _refit(img, start) == start


def test_side_striped_small_runways_do_not_lose_their_angle_to_the_refit() -> None:
    # the 0.9 m side stripe is under a pixel here: the edge is a bright band whose outer step
    # cannot be told from the stripe (see vision.subpixel), but the refit is on average better
    # than the edge-pixel fit and no case goes past the documented 2-3 deg
    striped = Look(side_stripes=True)
    edge, sub = [], []
    for a in SMALL:
        f = render(a, 320, 240, look=striped)
        roi = Roi(f.polygon, polygon_bbox(f.polygon, 320, 240))
        ecfg = EdgeConfig()
        crop = crop_roi(f.image, roi, ecfg)
        edges = EdgeDetector(ecfg).detect(crop.image, crop.polygon)
        for cfg, out in ((EDGE_FIT, edge), (SUBPIXEL, sub)):
            m = find_sidelines(edges, crop, roi, cfg)
            assert m.left is not None and m.right is not None
            out.append(max(abs(m.left.theta - f.left.theta), abs(m.right.theta - f.right.theta)))
    assert math.degrees(sum(sub) / len(sub)) < math.degrees(sum(edge) / len(edge))
    assert math.degrees(max(sub)) < 2.5
