"""Sub-pixel sidelines (vision.subpixel): a small runway at 320x240 keeps its angle."""

from __future__ import annotations

import math

import pytest
from vision_synth import Approach, Look, render

from vision.edges import EdgeConfig, EdgeDetector, crop_roi
from vision.geometry import polygon_bbox
from vision.lines import LinesConfig, find_sidelines
from vision.types import Roi

# A strip edged by the grass alone (no side stripes: the edge is one grey-level step), 320x240.
PLAIN = Look(side_stripes=False)
SMALL = [
    Approach(distance_m=700, width_m=45),
    Approach(distance_m=900, width_m=45, lateral_m=5, glide_deg=4),
    Approach(distance_m=400, width_m=20),
    Approach(distance_m=500, width_m=18, lateral_m=3, glide_deg=5, yaw_deg=1),
    Approach(distance_m=300, width_m=15),
    Approach(distance_m=600, width_m=30, lateral_m=-4, glide_deg=5, yaw_deg=-1),
    Approach(distance_m=800, width_m=45, lateral_m=8, glide_deg=5, yaw_deg=2),
]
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
