"""The airport as plain geometry arrays: pavement quads, solid boxes and light points.

Everything that is not the runways themselves is procedural and seeded by ``Airport.seed``: a
parallel taxiway with links, an apron with a terminal, hangars and a tower on one side, tree lines
in the fields. The runway lights follow Annex 14 in spirit: edge lights every 60 m (yellow over
the last 600 m), green threshold and red end lights, a 900 m approach light line with a crossbar
at 300 m, and a four-unit PAPI on the left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.markings import aiming_point_layout
from scenes.types import Airport, RunwayGeometry, SurfaceId

ASPHALT_ALBEDO = (0.085, 0.085, 0.09)
CONCRETE_ALBEDO = (0.30, 0.29, 0.27)
TAXIWAY_ALBEDO = (0.10, 0.10, 0.105)
APRON_ALBEDO = (0.26, 0.25, 0.24)


@dataclass(frozen=True)
class FlatQuad:
    """A pavement rectangle on the ground: (4, 2) ENU xy and (4, 2) local (along, right) coords."""

    xy: np.ndarray
    local: np.ndarray
    surface_id: SurfaceId
    albedo: tuple[float, float, float]


@dataclass(frozen=True)
class AirportGeometry:
    pavements: list[FlatQuad]  # taxiways and apron, drawn before the runways
    solids: np.ndarray  # (N, 10) float32 triangles: pos3, normal3, albedo3, id
    lights: np.ndarray  # (M, 11) float32: pos3, rgb3, dir3, kind, papi_deg


def runway_albedo(rwy: RunwayGeometry) -> tuple[float, float, float]:
    return CONCRETE_ALBEDO if rwy.surface.startswith("concrete") else ASPHALT_ALBEDO


def runway_quad(rwy: RunwayGeometry, extra_m: float = 0.0) -> FlatQuad:
    """The paved surface of ``rwy``; local coords are (along, right) in its landing frame."""
    s0 = -rwy.displaced_threshold_m - extra_m
    s1 = rwy.length_m - rwy.displaced_threshold_m + extra_m
    h = rwy.width_m / 2 + extra_m
    along, right = np.array([s0, s1, s1, s0]), np.array([-h, -h, h, h])
    xy = rwy.to_enu(along, right)[:, :2]
    return FlatQuad(xy, np.column_stack([along, right]), SurfaceId.RUNWAY, runway_albedo(rwy))


def _rect_on(
    rwy: RunwayGeometry, s0: float, s1: float, t0: float, t1: float, sid: SurfaceId, albedo: tuple[float, float, float]
) -> FlatQuad:
    along, right = np.array([s0, s1, s1, s0]), np.array([t0, t0, t1, t1])
    return FlatQuad(rwy.to_enu(along, right)[:, :2], np.column_stack([along, right]), sid, albedo)


def _box(centre: np.ndarray, size: np.ndarray, yaw: float, albedo, sid: SurfaceId) -> np.ndarray:
    """12 triangles of a box standing on the ground, as (36, 10) rows."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    hx, hy, hz = size / 2
    corners = np.array([[x, y, z] for z in (0, 2 * hz) for y in (-hy, hy) for x in (-hx, hx)])
    corners = corners @ rot.T + centre
    faces = [
        ((0, 1, 3, 2), (0, 0, -1)),
        ((4, 6, 7, 5), (0, 0, 1)),
        ((0, 4, 5, 1), (0, -1, 0)),
        ((2, 3, 7, 6), (0, 1, 0)),
        ((0, 2, 6, 4), (-1, 0, 0)),
        ((1, 5, 7, 3), (1, 0, 0)),
    ]
    rows = []
    for (a, b, cc, d), n in faces:
        nn = rot @ np.array(n, dtype=float)
        for i in (a, b, cc, a, cc, d):
            rows.append([*corners[i], *nn, *albedo, float(sid)])
    return np.array(rows, dtype=np.float32)


def _surroundings(
    rwy: RunwayGeometry, rng: np.random.Generator, with_buildings: bool, with_trees: bool
) -> tuple[list[FlatQuad], list[np.ndarray]]:
    side = 1.0 if rng.random() < 0.5 else -1.0
    s0, s1 = -rwy.displaced_threshold_m, rwy.length_m - rwy.displaced_threshold_m
    off = max(120.0, rwy.width_m / 2 + 100.0)  # taxiway centreline from the runway's
    tw = 18.0 if rwy.width_m < 40 else 23.0
    quads = [
        _rect_on(
            rwy, s0, s1, *sorted((side * (off - tw / 2), side * (off + tw / 2))), SurfaceId.TAXIWAY, TAXIWAY_ALBEDO
        )
    ]
    for frac in (0.0, 0.35, 0.7, 1.0):  # link taxiways
        s = s0 + frac * (s1 - s0)
        s = min(max(s, s0 + tw / 2), s1 - tw / 2)
        t_in, t_out = side * rwy.width_m / 2, side * (off - tw / 2)
        quads.append(_rect_on(rwy, s - tw / 2, s + tw / 2, *sorted((t_in, t_out)), SurfaceId.TAXIWAY, TAXIWAY_ALBEDO))
    a0 = s0 + rng.uniform(0.3, 0.5) * (s1 - s0)
    a1 = min(a0 + rng.uniform(250, 450), s1)
    depth = rng.uniform(110, 170)
    t_a, t_b = side * (off + tw / 2), side * (off + tw / 2 + depth)
    quads.append(_rect_on(rwy, a0, a1, *sorted((t_a, t_b)), SurfaceId.APRON, APRON_ALBEDO))
    solids: list[np.ndarray] = []
    yaw = np.pi / 2 - np.radians(rwy.heading_deg)
    if with_buildings:
        t_b_far = side * (off + tw / 2 + depth + 30)
        s = a0
        while s < a1:
            w = rng.uniform(35, 70)
            kind = rng.random()
            h = rng.uniform(10, 16) if kind < 0.6 else rng.uniform(6, 9)
            d = rng.uniform(30, 50)
            albedo = (0.55, 0.56, 0.58) if kind < 0.6 else (0.45, 0.36, 0.30)
            centre = rwy.to_enu(np.array(s + w / 2), np.array(t_b_far + side * d / 2))
            solids.append(_box(centre, np.array([w, d, h]), yaw, albedo, SurfaceId.BUILDING))
            s += w + rng.uniform(8, 25)
        tower = rwy.to_enu(np.array(a1 + 40.0), np.array(t_b_far))
        solids.append(_box(tower, np.array([6.0, 6.0, 28.0]), yaw, (0.7, 0.7, 0.68), SurfaceId.BUILDING))
    if with_trees:
        for _ in range(14):
            # tree lines beyond the airfield, mostly parallel or across the runway axis
            s_c = rng.uniform(s0 - 1500, s1 + 1500)
            t_c = rng.choice([-1, 1]) * rng.uniform(450, 1600)
            # lines across the axis grow away from the runway, never over it
            across = yaw - np.sign(t_c) * np.pi / 2
            ang = (yaw if rng.random() < 0.5 else across) + rng.normal(0, 0.15)
            n = int(rng.integers(6, 20))
            step = rng.uniform(12, 20)
            base = rwy.to_enu(np.array(s_c), np.array(t_c))
            for k in range(n):
                c = base + k * step * np.array([np.cos(ang), np.sin(ang), 0.0])
                size = np.array([step * 1.1, rng.uniform(7, 12), rng.uniform(8, 17)])
                g = rng.uniform(0.6, 1.0)
                solids.append(_box(c, size, ang, (0.05 * g, 0.11 * g, 0.04 * g), SurfaceId.TREE))
    return quads, solids


def _light_rows(pos: np.ndarray, rgb, direction: np.ndarray, kind: float, papi: float = 0.0) -> np.ndarray:
    pos = np.atleast_2d(pos)
    n = len(pos)
    return np.column_stack(
        [pos, np.tile(rgb, (n, 1)), np.tile(direction, (n, 1)), np.full(n, kind), np.full(n, papi)]
    ).astype(np.float32)


def runway_lights(rwy: RunwayGeometry) -> np.ndarray:
    """(M, 11) rows: pos3, rgb3, emission dir3, kind (0 omni, 1 directional, 2 PAPI), PAPI deg."""
    if not rwy.lighted:
        return np.zeros((0, 11), np.float32)
    lda = rwy.landing_distance_available_m
    towards_approach = -rwy.axis_enu
    white, yellow = (1.0, 0.93, 0.78), (1.0, 0.75, 0.25)
    green, red = (0.2, 1.0, 0.35), (1.0, 0.1, 0.05)
    h = rwy.width_m / 2 + 1.5
    rows = []
    s = np.arange(0.0, lda + 1e-6, 60.0)
    for t in (-h, h):
        for colour, sel in ((white, s < lda - 600), (yellow, s >= lda - 600)):
            if np.any(sel):
                p = rwy.to_enu(s[sel], np.full(sel.sum(), t)) + [0, 0, 0.4]
                rows.append(_light_rows(p, colour, np.zeros(3), 0.0))
    t = np.arange(-rwy.width_m / 2, rwy.width_m / 2 + 1e-6, 3.0)
    rows.append(_light_rows(rwy.to_enu(np.zeros_like(t), t) + [0, 0, 0.3], green, towards_approach, 1.0))
    rows.append(_light_rows(rwy.to_enu(np.full_like(t, lda), t) + [0, 0, 0.3], red, towards_approach, 1.0))
    # approach lights: centre line of 5-lamp bars every 30 m, crossbar at 300 m
    for d in np.arange(30.0, 900.0 + 1e-6, 30.0):
        tt = np.linspace(-2.0, 2.0, 5)
        rows.append(
            _light_rows(
                rwy.to_enu(np.full(5, -d - rwy.displaced_threshold_m), tt) + [0, 0, 1.0], white, towards_approach, 1.0
            )
        )
    tt = np.arange(-15.0, 15.1, 1.5)
    rows.append(
        _light_rows(
            rwy.to_enu(np.full_like(tt, -300.0 - rwy.displaced_threshold_m), tt) + [0, 0, 1.0],
            white,
            towards_approach,
            1.0,
        )
    )
    # PAPI, left side, abeam the aiming point; the unit nearest the runway has the highest setting
    ap_s = aiming_point_layout(lda)[0]
    for i, deg in enumerate((3.5, 3.1667, 2.8333, 2.5)):
        p = rwy.to_enu(np.array([ap_s]), np.array([-(rwy.width_m / 2 + 15.0 + 9.0 * i)])) + [0, 0, 0.8]
        rows.append(_light_rows(p, white, towards_approach, 2.0, deg))
    return np.concatenate(rows)


def build_geometry(airport: Airport) -> AirportGeometry:
    """All non-runway geometry and the lights of every runway (seeded, deterministic)."""
    rng = np.random.default_rng(airport.seed)
    pavements, solids = _surroundings(airport.runway, rng, airport.buildings, airport.trees)
    lights = [runway_lights(r) for r in (airport.runway, *airport.other_runways)]
    solid = np.concatenate(solids) if solids else np.zeros((0, 10), np.float32)
    return AirportGeometry(pavements, solid, np.concatenate(lights))
