"""Runway markings per ICAO Annex 14 (Vol. I, 5.2), as polygons in the runway frame.

The runway frame is (along_m, right_m): along the landing direction from the landing threshold,
and to the right of it. Each end of the runway gets its own set, built in that end's own frame
and mirrored into the landing frame. Sizes follow Annex 14: threshold stripes by width, designation
9 m high beyond them, aiming point and touchdown-zone pairs by landing distance available (Table 5-1,
5.2.6), centreline 30 m stripes and 20 m gaps, side stripes, displaced-threshold arrows.
Which of them a runway carries depends on its class (``scenes.runway_class``); unpaved runways
(grass, gravel, dirt) carry none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.glyphs import glyph_polygons
from scenes.runway_class import class_marks, runway_class_of
from scenes.types import RunwayClass, RunwayGeometry

# Annex 14, 5.2.4.5: number of threshold stripes by runway width (m).
STRIPES_BY_WIDTH_M = ((18.0, 4), (23.0, 6), (30.0, 8), (45.0, 12), (60.0, 16))
THRESHOLD_OFFSET_M = 6.0  # stripes begin 6 m from the threshold
THRESHOLD_STRIPE_LENGTH_M = 30.0
DESIGNATION_GAP_M = 12.0  # between the stripes and the designation
GLYPH_HEIGHT_M, GLYPH_WIDTH_M = 9.0, 3.0
CENTRELINE_STRIPE_M, CENTRELINE_GAP_M = 30.0, 20.0


@dataclass(frozen=True)
class EndMarkings:
    """Polygons of one runway end, in that end's frame (along_m, right_m), each (N, 2)."""

    threshold_stripes: list[np.ndarray]
    designation: list[np.ndarray]
    aiming_point: list[np.ndarray]
    touchdown_zone: list[np.ndarray]
    displaced: list[np.ndarray]
    designation_end_m: float  # where the centreline may begin

    def all(self) -> list[np.ndarray]:
        return [*self.threshold_stripes, *self.designation, *self.aiming_point, *self.touchdown_zone, *self.displaced]

    def for_class(self, runway_class: RunwayClass, lda_m: float) -> list[np.ndarray]:
        """The polygons a runway end of ``runway_class`` carries (the same order as ``all``)."""
        marks = class_marks(runway_class, lda_m)
        return [
            *self.threshold_stripes,
            *self.designation,
            *(self.aiming_point if marks.aiming_point else []),
            *(self.touchdown_zone if marks.touchdown_zone else []),
            *self.displaced,
        ]


def _rect(s0: float, s1: float, t0: float, t1: float) -> np.ndarray:
    return np.array([[s0, t0], [s1, t0], [s1, t1], [s0, t1]], dtype=np.float64)


def threshold_stripe_count(width_m: float) -> int:
    """Annex 14 stripe count for a runway width: 18→4, 23→6, 30→8, 45→12, 60→16."""
    count = STRIPES_BY_WIDTH_M[0][1]
    for w, n in STRIPES_BY_WIDTH_M:
        if width_m >= w - 0.5:
            count = n
    return count


def threshold_stripes(width_m: float) -> list[np.ndarray]:
    """Equal stripes and spaces, a double space at the centreline; they reach to 3 m from the edge
    or 27 m from the centreline, whichever is less (Annex 14, 5.2.4.6-7)."""
    per_side = threshold_stripe_count(width_m) // 2
    extent = min(width_m / 2 - 3.0, 27.0)
    w = extent / (2 * per_side)
    s0, s1 = THRESHOLD_OFFSET_M, THRESHOLD_OFFSET_M + THRESHOLD_STRIPE_LENGTH_M
    out = []
    for k in range(per_side):
        t_in = w + 2 * k * w
        out.append(_rect(s0, s1, t_in, t_in + w))
        out.append(_rect(s0, s1, -t_in - w, -t_in))
    return out


def _designation(designator: str, s_start: float, stroke_m: float) -> tuple[list[np.ndarray], float]:
    """Numbers centred on the centreline; a letter (L/C/R) gets its own row nearer the threshold."""
    digits = "".join(c for c in designator if c.isdigit())
    letters = "".join(c for c in designator.upper() if c in "LCR")
    if not digits or len(digits) > 2:
        raise ValueError(f"runway designator must have 1 or 2 digits, got {designator!r}")
    polys: list[np.ndarray] = []
    s = s_start
    rows = ([letters] if letters else []) + [digits]
    for row in rows:
        gap = 1.5
        total = len(row) * GLYPH_WIDTH_M + (len(row) - 1) * gap
        t = -total / 2
        for ch in row:
            # glyph x is the runway's right, glyph y the along axis
            for q in glyph_polygons(ch, (t, s), GLYPH_WIDTH_M, GLYPH_HEIGHT_M, stroke_m):
                polys.append(q[:, ::-1].copy())
            t += GLYPH_WIDTH_M + gap
        s += GLYPH_HEIGHT_M + 3.0
    return polys, s - 3.0


def aiming_point_layout(lda_m: float) -> tuple[float, float, float, float]:
    """(start from threshold, stripe length, stripe width, inner lateral spacing), Table 5-1."""
    if lda_m < 800:
        return 150.0, 30.0, 4.0, 6.0
    if lda_m < 1200:
        return 250.0, 45.0, 6.0, 9.0
    if lda_m < 2400:
        return 300.0, 45.0, 6.0, 18.0
    return 400.0, 60.0, 9.0, 18.0


def touchdown_pairs(lda_m: float) -> int:
    """Number of touchdown-zone pairs by landing distance available (Annex 14, 5.2.6.3)."""
    for limit, pairs in ((900, 1), (1200, 2), (1500, 3), (2400, 4)):
        if lda_m < limit:
            return pairs
    return 6


def _aiming_and_tdz(width_m: float, lda_m: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    ap_s, ap_len, ap_w, ap_gap = aiming_point_layout(lda_m)
    ap_gap = min(ap_gap, width_m / 2)  # narrow runways: keep the paint on the pavement
    aiming = [
        _rect(ap_s, ap_s + ap_len, ap_gap / 2, ap_gap / 2 + ap_w),
        _rect(ap_s, ap_s + ap_len, -ap_gap / 2 - ap_w, -ap_gap / 2),
    ]
    tdz = []
    stripe_w, space = 1.8, 1.5
    for k in range(1, touchdown_pairs(lda_m) + 1):
        s = 150.0 * k
        if ap_s - 50 <= s <= ap_s + ap_len + 50 or s + 22.5 > lda_m / 2:
            continue  # Annex 14: pairs within 50 m of the aiming point are omitted
        bars = 3 if s <= 300 else 2 if s <= 600 else 1
        for b in range(bars):
            t_in = ap_gap / 2 + b * (stripe_w + space)
            if t_in + stripe_w > width_m / 2 - 1.0:
                break
            tdz.append(_rect(s, s + 22.5, t_in, t_in + stripe_w))
            tdz.append(_rect(s, s + 22.5, -t_in - stripe_w, -t_in))
    return aiming, tdz


def _arrow(s_tip: float, length_m: float, shaft_w: float, head_w: float, head_len: float) -> list[np.ndarray]:
    shaft = _rect(s_tip - length_m, s_tip - head_len, -shaft_w / 2, shaft_w / 2)
    head = np.array([[s_tip - head_len, -head_w / 2], [s_tip, 0.0], [s_tip - head_len, head_w / 2]])
    return [shaft, head]


def _displaced_area(width_m: float, displaced_m: float) -> list[np.ndarray]:
    """Transverse bar at the threshold, a row of arrowheads before it, arrows on the centreline."""
    if displaced_m < 30.0:
        return []
    polys = [_rect(0.0, 1.8, -width_m / 2 + 1.0, width_m / 2 - 1.0)]
    n_heads = max(2, int(width_m // 12))
    for i in range(n_heads):
        t = -width_m / 2 + (i + 0.5) * width_m / n_heads
        polys.append(np.array([[-10.0, t - 2.0], [-3.0, t], [-10.0, t + 2.0]]))
    s = -20.0
    while s - 30.0 > -displaced_m + 5.0:
        polys.extend(_arrow(s, 30.0, 0.9, 4.5, 7.0))
        s -= 60.0
    return polys


def end_markings(width_m: float, lda_m: float, designator: str, displaced_m: float) -> EndMarkings:
    """All markings of one runway end, in that end's frame."""
    stripes = threshold_stripes(width_m)
    s_des = THRESHOLD_OFFSET_M + THRESHOLD_STRIPE_LENGTH_M + DESIGNATION_GAP_M
    stroke = 0.9 if width_m >= 30 else 0.7
    designation, s_end = _designation(designator, s_des, stroke)
    aiming, tdz = _aiming_and_tdz(width_m, lda_m)
    return EndMarkings(stripes, designation, aiming, tdz, _displaced_area(width_m, displaced_m), s_end)


def centreline_width_m(width_m: float) -> float:
    return 0.9 if width_m >= 45 else 0.45 if width_m >= 23 else 0.3


def runway_markings(rwy: RunwayGeometry, others: tuple[RunwayGeometry, ...] = ()) -> list[np.ndarray]:
    """Every paint polygon of the runway, in the landing frame (along_m, right_m), each (N, 2).

    The marks follow the runway's class (``rwy.runway_class``, or inferred with the airport's
    ``others`` runways); an unpaved runway has none. Both ends get the same class.
    """
    if not rwy.paved:
        return []
    runway_class = runway_class_of(rwy, others)
    lda = rwy.landing_distance_available_m
    far = lda  # the opposite threshold, in the landing frame
    land = end_markings(rwy.width_m, lda, rwy.designator, rwy.displaced_threshold_m)
    opp = end_markings(rwy.width_m, lda, rwy.opposite_designator, rwy.opposite_displaced_threshold_m)
    polys = land.for_class(runway_class, lda)
    for p in opp.for_class(runway_class, lda):  # mirror: along' = far - along, right' = -right
        polys.append(np.column_stack([far - p[:, 0], -p[:, 1]]))
    # centreline between the designations, stripes laid from the landing end
    s, s_stop = land.designation_end_m + DESIGNATION_GAP_M, far - opp.designation_end_m - DESIGNATION_GAP_M
    cw = centreline_width_m(rwy.width_m) / 2
    while s + CENTRELINE_STRIPE_M <= s_stop:
        polys.append(_rect(s, s + CENTRELINE_STRIPE_M, -cw, cw))
        s += CENTRELINE_STRIPE_M + CENTRELINE_GAP_M
    if not class_marks(runway_class, lda).side_stripes:
        return polys
    # side stripes between the thresholds, outer edge on the runway edge
    sw = 0.9 if rwy.width_m >= 30 else 0.45
    h = rwy.width_m / 2
    polys.append(_rect(0.0, far, h - sw, h))
    polys.append(_rect(0.0, far, -h, -h + sw))
    return polys
