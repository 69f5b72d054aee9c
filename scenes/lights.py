"""Aeronautical ground lights of a runway, as point rows for the renderer's sprite pass.

Layout, spacing and colours from ICAO Annex 14 Vol I ch. 5.3 (figures carried over):

- Approach lighting (5.3.4), on the extended centreline before the landing threshold:
  * ``simple``: centreline lamps every 60 m over 420 m, a 30 m crossbar at 300 m;
  * ``cat1`` (precision CAT I, Calvert-like): 5-lamp centreline barrettes (4 m) every 30 m over
    900 m, the 30 m crossbar at 300 m and further crossbars every 150 m (150 .. 750 m), wider
    with distance so they subtend about the same angle;
  * ``cat2`` (precision CAT II/III): CAT I beyond 300 m; in the inner 300 m centreline barrettes
    every 30 m, red side-row barrettes beside them in line with the touchdown-zone lights, and
    crossbars at 150 m and 300 m.
  All variable white but the side rows. Directional, towards the approach.
- PAPI (5.3.5): four units in a wing bar on the left, abeam the aiming point, the inner unit 15 m
  from the runway edge, 9 m apart; settings 3°30', 3°10', 2°50', 2°30' (inner highest).
- Threshold (5.3.10): green, every 3 m across the threshold. Runway end (5.3.11): red, evenly
  spaced, at least six. Both towards the approach (as the renderer only needs the landing side).
- Edge (5.3.9): white every 60 m, yellow over the last 600 m (caution zone), omnidirectional.
- Centreline (5.3.12, on precision runways): every 30 m (``cat1``) or 15 m (``cat2``); white up to
  900 m from the end, alternate red and white from 900 m to 300 m, red over the last 300 m.
- Touchdown zone (5.3.13, ``cat2``): pairs of 4-lamp barrettes (1.5 m apart) every 30 m from
  the threshold to 900 m (or half the landing distance), innermost lamps 18 m apart.

The type (``RunwayGeometry.approach_lights``) is inferred when "auto" (``approach_type``): unlit
runways none; lighted runways of >= 3000 m and >= 45 m wide CAT II (the hubs that publish
CAT II/III); lighted runways of >= 1800 m and >= 30 m wide CAT I (a jet runway with an ILS);
other lighted runways of >= 800 m simple; shorter lighted strips none.
"""

from __future__ import annotations

import numpy as np

from scenes.markings import aiming_point_layout
from scenes.types import RunwayGeometry, SurfaceId

# the lamps' id pass (with shaders.LIGHT_VS): each shining lamp's disc writes SurfaceId.LIGHT
LIGHT_ID_FS = f"""
layout(location = 1) out uint o_id;
void main() {{ o_id = {int(SurfaceId.LIGHT)}u; }}
"""

WHITE = (1.0, 0.93, 0.78)
YELLOW = (1.0, 0.75, 0.25)
GREEN = (0.2, 1.0, 0.35)
RED = (1.0, 0.1, 0.05)
OMNI, DIRECTIONAL, PAPI = 0.0, 1.0, 2.0
PAPI_SETTINGS_DEG = (3.5, 3.1667, 2.8333, 2.5)  # inner unit first
EDGE_SPACING_M = 60.0
CAUTION_ZONE_M = 600.0
TDZ_GAUGE_M = 18.0  # lateral distance between the innermost lamps of a TDZ pair


def approach_type(rwy: RunwayGeometry) -> str:
    """The approach lighting system of ``rwy``: its setting, or the rule above for "auto"."""
    if rwy.approach_lights != "auto":
        return rwy.approach_lights
    if not rwy.lighted:
        return "none"
    if rwy.length_m >= 3000.0 and rwy.width_m >= 45.0:
        return "cat2"
    if rwy.length_m >= 1800.0 and rwy.width_m >= 30.0:
        return "cat1"
    return "simple" if rwy.length_m >= 800.0 else "none"


def _rows(pos: np.ndarray, rgb, direction: np.ndarray, kind: float, papi: float = 0.0) -> np.ndarray:
    pos = np.atleast_2d(pos)
    n = len(pos)
    return np.column_stack(
        [pos, np.tile(rgb, (n, 1)), np.tile(direction, (n, 1)), np.full(n, kind), np.full(n, papi)]
    ).astype(np.float32)


def _at(rwy: RunwayGeometry, along: np.ndarray, right: np.ndarray, z: float) -> np.ndarray:
    along, right = np.broadcast_arrays(np.asarray(along, float), np.asarray(right, float))
    return rwy.to_enu(along.ravel(), right.ravel()) + [0.0, 0.0, z]


def _bar(along: float, centre: float, length: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Lamps of a barrette or crossbar across the axis at ``along``, centred ``centre`` right."""
    t = centre + np.arange(-length / 2, length / 2 + 1e-6, step)
    return np.full_like(t, along), t


def approach_positions(rwy: RunwayGeometry, kind: str) -> list[tuple[np.ndarray, np.ndarray, tuple]]:
    """(along, right, colour) groups of the approach lights; along < 0 is before the threshold."""
    groups: list[tuple[np.ndarray, np.ndarray, tuple]] = []
    if kind == "simple":
        for d in np.arange(60.0, 420.0 + 1e-6, 60.0):
            groups.append((np.array([-d]), np.array([0.0]), WHITE))
        groups.append((*_bar(-300.0, 0.0, 30.0, 1.5), WHITE))
        return groups
    if kind not in ("cat1", "cat2"):
        return groups
    for d in np.arange(30.0, 900.0 + 1e-6, 30.0):
        groups.append((*_bar(-d, 0.0, 4.0, 1.0), WHITE))  # 5-lamp centreline barrettes
    crossbars = {150.0: 18.0, 300.0: 30.0} if kind == "cat2" else {}
    if kind == "cat1":
        crossbars = {150.0: 18.0, 300.0: 30.0, 450.0: 36.0, 600.0: 42.0, 750.0: 48.0}
    for d, length in crossbars.items():
        groups.append((*_bar(-d, 0.0, length, 1.5), WHITE))
    if kind == "cat2":
        side = TDZ_GAUGE_M / 2 + 1.5  # the side rows line up with the TDZ barrettes
        for d in np.arange(30.0, 270.0 + 1e-6, 30.0):
            for sgn in (-1.0, 1.0):
                groups.append((*_bar(-d, sgn * side, 3.0, 1.5), RED))
    return groups


def centreline_positions(rwy: RunwayGeometry, kind: str) -> list[tuple[np.ndarray, tuple]]:
    """(along, colour) groups of the runway centreline lights (precision runways only)."""
    if kind not in ("cat1", "cat2"):
        return []
    lda = rwy.landing_distance_available_m
    step = 15.0 if kind == "cat2" else 30.0
    s = np.arange(step, lda - step / 2, step)
    to_end = lda - s
    k = np.arange(len(s))
    if lda >= 1800.0:
        alt_start = 900.0
    else:
        alt_start = lda / 2
    red = (to_end < 300.0) | ((to_end < alt_start) & (k % 2 == 1))
    return [(s[~red], WHITE), (s[red], RED)]


def tdz_positions(rwy: RunwayGeometry, kind: str) -> np.ndarray:
    """(N, 2) along, right of the touchdown-zone lamps (``cat2`` only)."""
    if kind != "cat2":
        return np.zeros((0, 2))
    reach = min(900.0, rwy.landing_distance_available_m / 2)
    pts = []
    for s in np.arange(60.0, reach + 1e-6, 30.0):
        for sgn in (-1.0, 1.0):
            for j in range(4):
                pts.append((s, sgn * (TDZ_GAUGE_M / 2 + 1.5 * j)))
    return np.array(pts)


def papi_positions(rwy: RunwayGeometry) -> np.ndarray:
    """(4, 2) along, right of the PAPI units, inner unit first."""
    ap_s = aiming_point_layout(rwy.landing_distance_available_m)[0]
    return np.array([(ap_s, -(rwy.width_m / 2 + 15.0 + 9.0 * i)) for i in range(4)])


def runway_lights(rwy: RunwayGeometry) -> np.ndarray:
    """(M, 11) rows: pos3, rgb3, emission dir3, kind (0 omni, 1 directional, 2 PAPI), PAPI deg.
    None for an unlit runway."""
    if not rwy.lighted:
        return np.zeros((0, 11), np.float32)
    kind = approach_type(rwy)
    lda = rwy.landing_distance_available_m
    towards_approach = -rwy.axis_enu
    omni = np.zeros(3)
    h = rwy.width_m / 2 + 1.5
    rows = []
    s = np.arange(0.0, lda + 1e-6, EDGE_SPACING_M)
    for colour, sel in ((WHITE, s < lda - CAUTION_ZONE_M), (YELLOW, s >= lda - CAUTION_ZONE_M)):
        if np.any(sel):
            for t in (-h, h):
                rows.append(_rows(_at(rwy, s[sel], t, 0.4), colour, omni, OMNI))
    t = np.arange(-rwy.width_m / 2, rwy.width_m / 2 + 1e-6, 3.0)
    rows.append(_rows(_at(rwy, 0.0, t, 0.3), GREEN, towards_approach, DIRECTIONAL))
    n_end = max(6, int(rwy.width_m // 6) + 1)
    rows.append(_rows(_at(rwy, lda, np.linspace(-rwy.width_m / 2, rwy.width_m / 2, n_end), 0.3), RED,
                      towards_approach, DIRECTIONAL))
    # the approach lights stand on the ground before the *paved* start when the threshold is displaced
    for along, right, colour in approach_positions(rwy, kind):
        rows.append(_rows(_at(rwy, along - rwy.displaced_threshold_m * (along < 0), right, 1.0), colour,
                          towards_approach, DIRECTIONAL))
    for along, colour in centreline_positions(rwy, kind):
        if len(along):
            rows.append(_rows(_at(rwy, along, 0.0, 0.05), colour, towards_approach, DIRECTIONAL))
    tdz = tdz_positions(rwy, kind)
    if len(tdz):
        rows.append(_rows(_at(rwy, tdz[:, 0], tdz[:, 1], 0.05), WHITE, towards_approach, DIRECTIONAL))
    for (a, r), deg in zip(papi_positions(rwy), PAPI_SETTINGS_DEG, strict=True):
        rows.append(_rows(_at(rwy, a, r, 0.8), WHITE, towards_approach, PAPI, deg))
    return np.concatenate(rows)
