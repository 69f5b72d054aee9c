"""Stroke glyphs for runway designations (digits 0-9 and the letters L, C, R).

Our own simple block forms in the proportions of ICAO Annex 14 (Figure 5-3: characters 9 m high,
about 3 m wide), not a font file. A glyph is a list of strokes in a unit box (x right, y up = away
from the threshold, as the approaching pilot reads it); ``glyph_polygons`` turns strokes into
filled quadrilaterals of a given stroke width, with square caps so that corners close.
"""

from __future__ import annotations

import numpy as np

Stroke = tuple[tuple[float, float], tuple[float, float]]

_BOX = [((0, 0), (1, 0)), ((1, 0), (1, 1)), ((1, 1), (0, 1)), ((0, 1), (0, 0))]

GLYPHS: dict[str, list[Stroke]] = {
    "0": _BOX,
    "1": [((0.6, 0), (0.6, 1)), ((0.6, 1), (0.2, 0.8))],
    "2": [((0, 1), (1, 1)), ((1, 1), (1, 0.5)), ((1, 0.5), (0, 0.5)), ((0, 0.5), (0, 0)), ((0, 0), (1, 0))],
    "3": [((0, 1), (1, 1)), ((1, 1), (1, 0)), ((1, 0), (0, 0)), ((0.2, 0.5), (1, 0.5))],
    "4": [((0, 1), (0, 0.4)), ((0, 0.4), (1, 0.4)), ((0.75, 1), (0.75, 0))],
    "5": [((1, 1), (0, 1)), ((0, 1), (0, 0.55)), ((0, 0.55), (1, 0.55)), ((1, 0.55), (1, 0)), ((1, 0), (0, 0))],
    "6": [((1, 1), (0, 1)), ((0, 1), (0, 0)), ((0, 0), (1, 0)), ((1, 0), (1, 0.5)), ((1, 0.5), (0, 0.5))],
    "7": [((0, 1), (1, 1)), ((1, 1), (0.3, 0))],
    "8": [*_BOX, ((0, 0.5), (1, 0.5))],
    "9": [((0, 0), (1, 0)), ((1, 0), (1, 1)), ((1, 1), (0, 1)), ((0, 1), (0, 0.5)), ((0, 0.5), (1, 0.5))],
    "L": [((0, 1), (0, 0)), ((0, 0), (1, 0))],
    "C": [((1, 1), (0, 1)), ((0, 1), (0, 0)), ((0, 0), (1, 0))],
    "R": [((0, 0), (0, 1)), ((0, 1), (1, 1)), ((1, 1), (1, 0.5)), ((1, 0.5), (0, 0.5)), ((0.35, 0.5), (1, 0))],
}


def glyph_polygons(
    char: str, origin_xy: tuple[float, float], width_m: float, height_m: float, stroke_m: float
) -> list[np.ndarray]:
    """Quadrilaterals (each (4, 2), x right / y up, metres) drawing ``char`` in the given box.

    The stroke centre lines are inset by half a stroke so that the paint stays inside the box.
    """
    if char not in GLYPHS:
        raise ValueError(f"no glyph for {char!r}; available: {''.join(sorted(GLYPHS))}")
    x0, y0 = origin_xy
    h = stroke_m / 2
    sx, sy = width_m - stroke_m, height_m - stroke_m
    quads = []
    for (ax, ay), (bx, by) in GLYPHS[char]:
        a = np.array([x0 + h + ax * sx, y0 + h + ay * sy])
        b = np.array([x0 + h + bx * sx, y0 + h + by * sy])
        d = b - a
        n = float(np.hypot(*d))
        d = d / n if n > 0 else np.array([0.0, 1.0])
        p = np.array([-d[1], d[0]])
        a, b = a - d * h, b + d * h  # square caps
        quads.append(np.array([a - p * h, b - p * h, b + p * h, a + p * h]))
    return quads
