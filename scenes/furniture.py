"""Runway furniture: what is built around a runway's own pavement, as flat quads.

Facts from ICAO Annex 14 Vol I (design figures carried over, code numbers inferred from the
runway's length and width because the data carry neither):

- Shoulders (3.2): a runway of code letter D or E narrower than 60 m gets shoulders so that
  runway and shoulders are 60 m wide overall. We give them to paved runways from 45 m wide up to
  60 m (45 m is the width of code letter D/E runways at code number 3/4) where code D/E aircraft
  operate, which the data do not say: at large airports (``scenes.surroundings.airport_size``),
  or wherever the scenario asks (``Airport.shoulders``).
- Pre-threshold area (5.2.x, "pre-threshold marking"): paved surface before a threshold longer
  than 60 m that is not fit for normal use is marked with yellow chevrons over its whole length.
  We pave a blast pad / stopway beyond each end of the jet-class runways (lighted, >= 1800 m,
  >= 30 m wide): 60 m long under 2400 m of runway (no chevrons), 120 m from 2400 m (a stopway,
  chevrons pointing towards the runway, 45° arms, 0.9 m wide, 30 m apart as the FAA's blast pad
  marking spaces them).
- Runway turn pads (3.3): at an end that no parallel taxiway reaches, a pad on the left of the
  runway end (a 180° turn for a code D/E aircraft needs ~ 25 m beyond the runway's edge) with a
  tapered lead-in.
- Runway end safety area (3.5): graded, not paved, from the end of the strip (60 m beyond the
  runway end) over 90 m (code 1/2 instrument runways) or the recommended 240 m (code 3/4), twice
  the runway's width. Drawn as mown grass (``SurfaceId.GRASS``): a texture change, not pavement.

Quads carry their local (along, right) coordinates in the runway's own landing frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.types import RunwayGeometry, SurfaceId

ASPHALT_ALBEDO = (0.085, 0.085, 0.09)
CONCRETE_ALBEDO = (0.30, 0.29, 0.27)
SHOULDER_ALBEDO = (0.12, 0.12, 0.12)  # lighter, less-used asphalt than the runway
PAD_ALBEDO = (0.11, 0.105, 0.10)
CHEVRON_ALBEDO = (0.55, 0.42, 0.08)  # yellow paint
RESA_ALBEDO = (0.27, 0.38, 0.14)  # mown grass, a little lighter than the airfield grass (0.24, 0.36, 0.12)

SHOULDERED_MIN_WIDTH_M = 45.0
SHOULDERED_TOTAL_M = 60.0
JET_MIN_LENGTH_M = 1800.0
STOPWAY_MIN_LENGTH_M = 2400.0
PRE_THRESHOLD_CHEVRON_M = 60.0  # chevrons only over paved areas longer than this
TURN_PAD_MIN_WIDTH_M = 30.0  # code letter C and wider: smaller aircraft turn on the runway


@dataclass(frozen=True)
class FlatQuad:
    """A flat patch on the ground: (4, 2) ENU xy and (4, 2) local (along, right) coords, in order
    around the quad (convex)."""

    xy: np.ndarray
    local: np.ndarray
    surface_id: SurfaceId
    albedo: tuple[float, float, float]


def runway_albedo(rwy: RunwayGeometry) -> tuple[float, float, float]:
    return CONCRETE_ALBEDO if rwy.surface.startswith("concrete") else ASPHALT_ALBEDO


def paved_span(rwy: RunwayGeometry) -> tuple[float, float]:
    """Along-track start and end of the paved runway in its landing frame."""
    return -rwy.displaced_threshold_m, rwy.length_m - rwy.displaced_threshold_m


def runway_quad(rwy: RunwayGeometry, extra_m: float = 0.0) -> FlatQuad:
    """The paved surface of ``rwy``; local coords are (along, right) in its landing frame."""
    s0, s1 = paved_span(rwy)
    h = rwy.width_m / 2 + extra_m
    return quad_on(rwy, [(s0 - extra_m, -h), (s1 + extra_m, -h), (s1 + extra_m, h), (s0 - extra_m, h)],
                   SurfaceId.RUNWAY, runway_albedo(rwy))


def quad_on(rwy: RunwayGeometry, pts: list[tuple[float, float]], sid: SurfaceId,
            albedo: tuple[float, float, float]) -> FlatQuad:
    """A quad from four (along, right) points of ``rwy``'s frame."""
    local = np.asarray(pts, dtype=np.float64)
    return FlatQuad(rwy.to_enu(local[:, 0], local[:, 1])[:, :2], local, sid, albedo)


def rect_on(rwy: RunwayGeometry, s0: float, s1: float, t0: float, t1: float, sid: SurfaceId,
            albedo: tuple[float, float, float]) -> FlatQuad:
    """The rectangle along s0..s1, right t0..t1 of ``rwy``'s frame."""
    return quad_on(rwy, [(s0, t0), (s1, t0), (s1, t1), (s0, t1)], sid, albedo)


def is_paved(rwy: RunwayGeometry) -> bool:
    """Grass, gravel and dirt runways get no paved furniture ("grass-edge" is asphalt with grassy
    edges); the one rule is ``RunwayGeometry.paved``."""
    return rwy.paved


def has_shoulders(rwy: RunwayGeometry, heavy: bool = True) -> bool:
    """Shoulders on a paved runway 45-60 m wide where code D/E aircraft use it (``heavy``: the
    airport's size class says so, or the scenario)."""
    return heavy and is_paved(rwy) and SHOULDERED_MIN_WIDTH_M <= rwy.width_m < SHOULDERED_TOTAL_M


def is_jet_runway(rwy: RunwayGeometry) -> bool:
    return is_paved(rwy) and rwy.lighted and rwy.length_m >= JET_MIN_LENGTH_M and rwy.width_m >= 30.0


def pad_length_m(rwy: RunwayGeometry) -> float:
    """Paved length beyond each end (blast pad or stopway), 0 when none."""
    if not is_jet_runway(rwy):
        return 0.0
    return 120.0 if rwy.length_m >= STOPWAY_MIN_LENGTH_M else 60.0


def overall_half_width_m(rwy: RunwayGeometry, heavy: bool = True) -> float:
    return SHOULDERED_TOTAL_M / 2 if has_shoulders(rwy, heavy) else rwy.width_m / 2


def shoulders(rwy: RunwayGeometry, heavy: bool = True) -> list[FlatQuad]:
    if not has_shoulders(rwy, heavy):
        return []
    s0, s1 = paved_span(rwy)
    h, H = rwy.width_m / 2, SHOULDERED_TOTAL_M / 2
    return [rect_on(rwy, s0, s1, -H, -h, SurfaceId.SHOULDER, SHOULDER_ALBEDO),
            rect_on(rwy, s0, s1, h, H, SurfaceId.SHOULDER, SHOULDER_ALBEDO)]


def _chevrons(rwy: RunwayGeometry, start: float, direction: float, length: float, half: float) -> list[FlatQuad]:
    """Yellow chevrons over a pad from ``start`` (the runway end) outwards by ``direction`` (+1 beyond
    the far end, -1 before the near end): apexes on the centreline towards the runway, arms at 45°
    back and out to the pad's sides, 30 m apart."""
    quads = []
    w = 0.9 * np.sqrt(2.0)  # along-track thickness of a 0.9 m stripe at 45°
    for apex in np.arange(15.0, length - w, 30.0):
        a_out = min(apex + half, length - w)
        for side in (-1.0, 1.0):
            t_out = side * (a_out - apex)
            pts = [(apex, 0.0), (a_out, t_out), (a_out + w, t_out), (apex + w, 0.0)]
            quads.append(quad_on(rwy, [(start + direction * a, t) for a, t in pts],
                                 SurfaceId.TAXIWAY_PAINT, CHEVRON_ALBEDO))
    return quads


def pads(rwy: RunwayGeometry, heavy: bool = True) -> list[FlatQuad]:
    """Blast pads / stopways beyond both ends (with chevrons when longer than 60 m)."""
    length = pad_length_m(rwy)
    if length <= 0:
        return []
    s0, s1 = paved_span(rwy)
    half = overall_half_width_m(rwy, heavy)
    quads = [rect_on(rwy, s0 - length, s0, -half, half, SurfaceId.PAD, PAD_ALBEDO),
             rect_on(rwy, s1, s1 + length, -half, half, SurfaceId.PAD, PAD_ALBEDO)]
    if length > PRE_THRESHOLD_CHEVRON_M:
        quads += _chevrons(rwy, s0, -1.0, length, rwy.width_m / 2)
        quads += _chevrons(rwy, s1, 1.0, length, rwy.width_m / 2)
    return quads


def turn_pad(rwy: RunwayGeometry, far_end: bool) -> list[FlatQuad]:
    """A turn pad at one end of ``rwy`` (far_end: the end the landing runs towards), left of the
    direction of travel towards that end; runways narrower than 30 m get none (small aircraft turn
    on the runway)."""
    if rwy.width_m < TURN_PAD_MIN_WIDTH_M or not is_paved(rwy):
        return []
    s0, s1 = paved_span(rwy)
    h = rwy.width_m / 2
    out = h + 25.0
    if far_end:  # travelling +along: left is -right
        e, d, side = s1, -1.0, -1.0
    else:
        e, d, side = s0, 1.0, 1.0
    body = [(e, side * h), (e + d * 60.0, side * h), (e + d * 60.0, side * out), (e, side * out)]
    taper = [(e + d * 60.0, side * h), (e + d * 110.0, side * h), (e + d * 110.0, side * (h + 0.5)),
             (e + d * 60.0, side * out)]
    return [quad_on(rwy, _ccw(body), SurfaceId.PAD, PAD_ALBEDO), quad_on(rwy, _ccw(taper), SurfaceId.PAD, PAD_ALBEDO)]


def _ccw(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The same quad wound one fixed way (the flat layers are not culled, but keep them tidy)."""
    a = np.asarray(pts)
    area = np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1])
    return pts if area > 0 else pts[::-1]


def resa_length_m(rwy: RunwayGeometry) -> float:
    """Runway end safety area length: none for short unlit strips, 90 m, or 240 m for code 3/4."""
    if rwy.length_m >= 1200.0:
        return 240.0
    return 90.0 if rwy.lighted else 0.0


def end_safety_areas(rwy: RunwayGeometry) -> list[FlatQuad]:
    """Both RESAs: from 60 m beyond the paved end (the strip's end) over ``resa_length_m``."""
    length = resa_length_m(rwy)
    if length <= 0:
        return []
    s0, s1 = paved_span(rwy)
    pad = pad_length_m(rwy)
    a, b = max(60.0, pad), max(60.0, pad) + length
    h = rwy.width_m
    return [rect_on(rwy, s0 - b, s0 - a, -h, h, SurfaceId.GRASS, RESA_ALBEDO),
            rect_on(rwy, s1 + a, s1 + b, -h, h, SurfaceId.GRASS, RESA_ALBEDO)]


def runway_furniture(rwy: RunwayGeometry, served_ends: tuple[bool, bool], heavy: bool = True) -> list[FlatQuad]:
    """Everything of ``rwy`` besides its pavement, in painter's order (graded ground first, paint
    last). ``served_ends``: whether a taxiway reaches the (near, far) end; the others get turn pads.
    ``heavy``: code D/E aircraft use the runway (shoulders)."""
    quads = end_safety_areas(rwy) + shoulders(rwy, heavy)
    if not served_ends[0]:
        quads += turn_pad(rwy, far_end=False)
    if not served_ends[1]:
        quads += turn_pad(rwy, far_end=True)
    return quads + pads(rwy, heavy)
