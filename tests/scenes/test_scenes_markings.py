import numpy as np
import pytest

from scenes.glyphs import glyph_polygons
from scenes.markings import (
    aiming_point_layout,
    end_markings,
    runway_markings,
    threshold_stripe_count,
    threshold_stripes,
    touchdown_pairs,
)
from scenes.types import RunwayGeometry


@pytest.mark.parametrize(("width", "count"), [(18, 4), (23, 6), (30, 8), (45, 12), (46, 12), (60, 16)])
def test_threshold_stripe_count_by_width(width, count):
    assert threshold_stripe_count(width) == count
    stripes = threshold_stripes(width)
    assert len(stripes) == count
    right = np.array([p[:, 1] for p in stripes])
    assert right.max() <= min(width / 2 - 3.0, 27.0) + 1e-9  # Annex 14: 3 m from the edge, 27 m max
    inner = sorted(abs(r).min() for r in right)[:2]
    widths = right.max(axis=1) - right.min(axis=1)
    assert inner[0] == pytest.approx(widths[0])  # double space at the centreline


def test_touchdown_and_aiming_point_by_landing_distance():
    assert touchdown_pairs(800) == 1 and touchdown_pairs(1300) == 3 and touchdown_pairs(3000) == 6
    assert aiming_point_layout(2000)[0] == 300.0 and aiming_point_layout(3000)[0] == 400.0
    m = end_markings(45.0, 3000.0, "16L", 0.0)
    assert m.aiming_point and all(p[:, 0].min() >= 400.0 for p in m.aiming_point)
    starts = sorted({float(p[:, 0].min()) for p in m.touchdown_zone})
    assert 150.0 in starts and all(abs(s - 400.0) > 50 for s in starts)  # none beside the aiming point


def test_designation_with_letter_and_displaced_arrows():
    m = end_markings(46.0, 2191.0, "16L", 95.0)
    along = np.concatenate([p[:, 0] for p in m.designation])
    assert along.min() >= 36.0 + 12.0 - 1e-9 and m.designation_end_m > 60.0  # two rows: L, then 16
    assert m.displaced and min(p[:, 0].min() for p in m.displaced) < -40.0
    with pytest.raises(ValueError, match="designator"):
        end_markings(46.0, 2000.0, "X", 0.0)
    with pytest.raises(ValueError, match="glyph"):
        glyph_polygons("Q", (0, 0), 3, 9, 0.9)


def test_all_paint_lies_on_the_pavement():
    rwy = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)
    pts = np.concatenate(runway_markings(rwy))
    assert pts[:, 0].min() >= -95.0 - 1e-6 and pts[:, 0].max() <= 2286.0 - 95.0 + 1e-6
    assert np.abs(pts[:, 1]).max() <= 23.0 + 1e-6
