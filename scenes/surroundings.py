"""What stands around the runways, by the size of the airport (seeded by ``Airport.seed``).

``airport_size`` classifies from the data (every runway's length, width, lighting):

- "strip": the longest runway is under 800 m or the widest under 20 m (glider and farm strips):
  at most one hangar (<= 8 m high) and a windsock; no taxiway, apron, terminal or tower.
- "large": the longest runway is >= 2500 m, or two or more runways are lighted: terminals,
  aprons with parked aircraft, a control tower, a parallel taxiway with connectors on every
  runway of >= 1200 m, a road and car parks.
- "regional" otherwise: a parallel taxiway over part of the landing runway's length with a
  stub to a small apron, a low terminal, two hangars.

The land around is seeded by region (the ICAO prefix's first letter gives the mix of forest and
town patches, the airport's seed places them) beyond 400 m of the runways' centrelines.

Ids: taxiways TAXIWAY (their yellow centreline TAXIWAY_PAINT), aprons, roads and car parks APRON
(paved, not for aircraft movement on the runway), hangars, terminals, the tower and parked
aircraft BUILDING, trees TREE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from scenes.furniture import SHOULDERED_TOTAL_M, FlatQuad, paved_span, rect_on
from scenes.types import Airport, RunwayGeometry, SurfaceId

AirportSize = Literal["strip", "regional", "large"]
TAXIWAY_ALBEDO = (0.10, 0.10, 0.105)
APRON_ALBEDO = (0.26, 0.25, 0.24)
ROAD_ALBEDO = (0.07, 0.07, 0.075)
TAXI_PAINT_ALBEDO = (0.55, 0.42, 0.08)
HANGAR_MAX_HEIGHT_M = 8.0
# forest and town patches per region (ICAO prefix letter): (forest patches, town patches)
REGION_MIX: dict[str, tuple[int, int]] = {"E": (4, 2), "L": (2, 4), "K": (2, 3), "C": (6, 1), "U": (6, 1)}
DEFAULT_MIX = (3, 2)


@dataclass(frozen=True)
class Surroundings:
    pavements: list[FlatQuad]
    solids: list[np.ndarray]  # (36k, 10) triangle rows each
    served_ends: dict[int, tuple[bool, bool]]  # runway index (0 landing) -> taxiway at (near, far) end


def airport_size(airport: Airport) -> AirportSize:
    runways = (airport.runway, *airport.other_runways)
    longest = max(r.length_m for r in runways)
    widest = max(r.width_m for r in runways)
    if longest < 800.0 or widest < 20.0:
        return "strip"
    if longest >= 2500.0 or sum(r.lighted for r in runways) >= 2:
        return "large"
    return "regional"


def box(centre: np.ndarray, size: np.ndarray, yaw: float, albedo, sid: SurfaceId, z0: float = 0.0) -> np.ndarray:
    """12 triangles of a box (length along ``yaw``, width, height) from ``z0`` up, as (36, 10) rows."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    hx, hy, hz = np.asarray(size, float) / 2
    corners = np.array([[x, y, z] for z in (z0, z0 + 2 * hz) for y in (-hy, hy) for x in (-hx, hx)])
    corners = corners @ rot.T + np.asarray(centre, float)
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


def _yaw(rwy: RunwayGeometry) -> float:
    return np.pi / 2 - np.radians(rwy.heading_deg)


def _at(rwy: RunwayGeometry, along: float, right: float) -> np.ndarray:
    return rwy.to_enu(np.array(along), np.array(right))


def parallel_taxiway(rwy: RunwayGeometry, side: float, s0: float, s1: float, links: tuple[float, ...]) -> tuple[
        list[FlatQuad], float, float]:
    """A parallel taxiway from s0 to s1 on ``side`` with perpendicular connectors at the ``links``
    fractions of its length; returns the quads, its centreline offset and its width."""
    off = max(120.0, rwy.width_m / 2 + 100.0)  # Annex 14 3.9: ~ 168 m for code 4 instrument; we keep it closer
    tw = 18.0 if rwy.width_m < 40 else 23.0
    tw = min(tw, rwy.width_m)  # never wider than the runway it serves
    lo, hi = sorted((side * (off - tw / 2), side * (off + tw / 2)))
    quads = [rect_on(rwy, s0, s1, lo, hi, SurfaceId.TAXIWAY, TAXIWAY_ALBEDO)]
    t_in = side * rwy.width_m / 2  # to the runway's edge: shoulders, drawn later, lie over the connector
    for frac in links:
        s = s0 + frac * (s1 - s0)
        s = min(max(s, s0 + tw / 2), s1 - tw / 2)
        quads.append(rect_on(rwy, s - tw / 2, s + tw / 2, *sorted((t_in, side * (off - tw / 2))),
                             SurfaceId.TAXIWAY, TAXIWAY_ALBEDO))
    # yellow centreline paint (0.15 m), along the taxiway and each connector
    quads.append(rect_on(rwy, s0, s1, side * off - 0.075, side * off + 0.075, SurfaceId.TAXIWAY_PAINT,
                         TAXI_PAINT_ALBEDO))
    for frac in links:
        s = min(max(s0 + frac * (s1 - s0), s0 + tw / 2), s1 - tw / 2)
        quads.append(rect_on(rwy, s - 0.075, s + 0.075, *sorted((t_in, side * off)), SurfaceId.TAXIWAY_PAINT,
                             TAXI_PAINT_ALBEDO))
    return quads, off, tw


def _hangar(rwy: RunwayGeometry, rng: np.random.Generator, along: float, right: float) -> np.ndarray:
    size = np.array([rng.uniform(20, 35), rng.uniform(15, 25), rng.uniform(5.0, HANGAR_MAX_HEIGHT_M)])
    return box(_at(rwy, along, right), size, _yaw(rwy), (0.45, 0.36, 0.30), SurfaceId.BUILDING)


def windsock(rwy: RunwayGeometry, along: float, right: float) -> list[np.ndarray]:
    """A 6 m mast and an orange sock pointing along the runway (ids BUILDING: a structure)."""
    p = _at(rwy, along, right)
    y = _yaw(rwy)
    return [box(p, np.array([0.2, 0.2, 6.0]), y, (0.6, 0.6, 0.6), SurfaceId.BUILDING),
            box(p + [1.8 * np.cos(y), 1.8 * np.sin(y), 0.0], np.array([3.6, 0.7, 0.7]), y, (0.8, 0.25, 0.03),
                SurfaceId.BUILDING, z0=5.2)]


def parked_aircraft(centre: np.ndarray, yaw: float, span_m: float) -> list[np.ndarray]:
    """A parked airliner as three boxes: fuselage, wing, fin (white, ids BUILDING)."""
    length = span_m * 1.05
    white = (0.72, 0.72, 0.74)
    fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return [box(centre, np.array([length, 0.11 * span_m, 0.11 * span_m]), yaw, white, SurfaceId.BUILDING, z0=1.0),
            box(centre - fwd * 0.05 * length, np.array([0.18 * span_m, span_m, 0.5]), yaw, white,
                SurfaceId.BUILDING, z0=1.6),
            box(centre - fwd * 0.45 * length, np.array([0.1 * span_m, 0.4, 0.15 * span_m]), yaw, white,
                SurfaceId.BUILDING, z0=1.0 + 0.11 * span_m)]


def _strip(airport: Airport, rng: np.random.Generator) -> Surroundings:
    rwy = airport.runway
    side = 1.0 if rng.random() < 0.5 else -1.0
    s0, s1 = paved_span(rwy)
    solids: list[np.ndarray] = []
    if airport.buildings:
        solids.append(_hangar(rwy, rng, s0 + rng.uniform(0.2, 0.5) * (s1 - s0), side * (rwy.width_m / 2 + 45.0)))
        solids += windsock(rwy, s0 + 60.0, side * (rwy.width_m / 2 + 25.0))
    # no taxiway reaches the ends (a strip wide enough gets turn pads there)
    return Surroundings([], solids, {i: (False, False) for i in range(1 + len(airport.other_runways))})


def _regional(airport: Airport, rng: np.random.Generator) -> Surroundings:
    rwy = airport.runway
    side = 1.0 if rng.random() < 0.5 else -1.0
    s0, s1 = paved_span(rwy)
    # a parallel taxiway over the middle of the runway, a stub at each of its ends
    a0 = s0 + rng.uniform(0.25, 0.4) * (s1 - s0)
    a1 = min(a0 + rng.uniform(400, 700), s1 - 50)
    quads, off, tw = parallel_taxiway(rwy, side, a0, a1, (0.0, 1.0))
    apron0 = a0 + rng.uniform(0.1, 0.3) * (a1 - a0)
    apron1 = min(apron0 + rng.uniform(120, 200), a1)
    depth = rng.uniform(60, 90)
    t_a, t_b = side * (off + tw / 2), side * (off + tw / 2 + depth)
    quads.append(rect_on(rwy, apron0, apron1, *sorted((t_a, t_b)), SurfaceId.APRON, APRON_ALBEDO))
    solids: list[np.ndarray] = []
    if airport.buildings:
        far = side * (off + tw / 2 + depth + 25)
        terminal = np.array([rng.uniform(40, 70), rng.uniform(18, 25), rng.uniform(6, 9)])
        solids.append(box(_at(rwy, (apron0 + apron1) / 2, far), terminal, _yaw(rwy), (0.55, 0.56, 0.58),
                          SurfaceId.BUILDING))
        for k in range(2):
            solids.append(_hangar(rwy, rng, apron1 + 40 + 45 * k, side * (off + tw / 2 + 30)))
        solids += windsock(rwy, s0 + 150.0, -side * (max(rwy.width_m, SHOULDERED_TOTAL_M) / 2 + 40.0))
    # the runway's ends are reached by backtracking: turn pads there
    return Surroundings(quads, solids, {i: (False, False) for i in range(1 + len(airport.other_runways))})


def _large(airport: Airport, rng: np.random.Generator) -> Surroundings:
    runways = (airport.runway, *airport.other_runways)
    quads: list[FlatQuad] = []
    solids: list[np.ndarray] = []
    served: dict[int, tuple[bool, bool]] = {}
    main_side = 1.0 if rng.random() < 0.5 else -1.0
    main_off = main_tw = 0.0
    for i, rwy in enumerate(runways):
        if rwy.length_m < 1200.0:
            served[i] = (False, False)
            continue
        side = main_side if i == 0 else (1.0 if rng.random() < 0.5 else -1.0)
        s0, s1 = paved_span(rwy)
        n_links = max(3, int((s1 - s0) // 600) + 1)
        q, off, tw = parallel_taxiway(rwy, side, s0, s1, tuple(np.linspace(0.0, 1.0, n_links)))
        quads += q
        served[i] = (True, True)
        if i == 0:
            main_off, main_tw = off, tw
    rwy = airport.runway
    s0, s1 = paved_span(rwy)
    side = main_side
    a0 = s0 + rng.uniform(0.25, 0.45) * (s1 - s0)
    a1 = min(a0 + rng.uniform(450, 750), s1)
    depth = rng.uniform(130, 180)
    t_a, t_b = side * (main_off + main_tw / 2), side * (main_off + main_tw / 2 + depth)
    quads.append(rect_on(rwy, a0, a1, *sorted((t_a, t_b)), SurfaceId.APRON, APRON_ALBEDO))
    far = side * (main_off + main_tw / 2 + depth)
    # a road behind the terminals along the apron, car parks beside it
    road_t = far + side * 75.0
    quads.append(rect_on(rwy, a0 - 300, a1 + 300, *sorted((road_t - 4.0, road_t + 4.0)), SurfaceId.APRON, ROAD_ALBEDO))
    for k in range(2):
        c0 = a0 + k * (a1 - a0) * 0.55
        quads.append(rect_on(rwy, c0, c0 + rng.uniform(80, 140), *sorted((road_t + side * 8, road_t + side * 60)),
                             SurfaceId.APRON, ROAD_ALBEDO))
    yaw = _yaw(rwy)
    if airport.buildings:
        s = a0
        while s < a1 - 30:
            w = rng.uniform(60, 120)
            w = min(w, a1 - s)
            d, h = rng.uniform(30, 45), rng.uniform(12, 18)
            solids.append(box(_at(rwy, s + w / 2, far + side * (d / 2 + 5)), np.array([w, d, h]), yaw,
                              (0.55, 0.56, 0.58), SurfaceId.BUILDING))
            s += w + rng.uniform(10, 30)
        solids.append(box(_at(rwy, a1 + 60.0, far), np.array([7.0, 7.0, 35.0]), yaw, (0.7, 0.7, 0.68),
                          SurfaceId.BUILDING))
        # parked aircraft nose-in at the stands along the apron's far edge
        nose_yaw = yaw - side * np.pi / 2  # towards the terminal
        span = rng.choice([34.0, 36.0, 60.0])
        s = a0 + 30.0
        while s < a1 - 30:
            if rng.random() < 0.75:
                solids += parked_aircraft(_at(rwy, s, far - side * 0.6 * span), nose_yaw, float(span))
            s += span + 12.0
        for k in range(3):
            solids.append(_hangar(rwy, rng, a1 + 150 + 50 * k, side * (main_off + main_tw / 2 + 35)))
    return Surroundings(quads, solids, served)


def land_patches(airport: Airport, rng: np.random.Generator) -> list[np.ndarray]:
    """Forest and town patches by region, and tree lines, beyond the airfield."""
    rwy = airport.runway
    s0, s1 = paved_span(rwy)
    yaw = _yaw(rwy)
    n_forest, n_town = REGION_MIX.get(airport.icao[:1].upper(), DEFAULT_MIX)
    solids: list[np.ndarray] = []
    if airport.trees:
        for _ in range(14):
            # tree lines, mostly parallel or across the runway axis, growing away from it
            s_c = rng.uniform(s0 - 1500, s1 + 1500)
            t_c = rng.choice([-1, 1]) * rng.uniform(450, 1600)
            across = yaw - np.sign(t_c) * np.pi / 2
            ang = (yaw if rng.random() < 0.5 else across) + rng.normal(0, 0.15)
            n = int(rng.integers(6, 20))
            step = rng.uniform(12, 20)
            base = _at(rwy, s_c, t_c)
            for k in range(n):
                c = base + k * step * np.array([np.cos(ang), np.sin(ang), 0.0])
                size = np.array([step * 1.1, rng.uniform(7, 12), rng.uniform(8, 17)])
                g = rng.uniform(0.6, 1.0)
                solids.append(box(c, size, ang, (0.05 * g, 0.11 * g, 0.04 * g), SurfaceId.TREE))
        for _ in range(n_forest):  # a block of woodland: a loose grid of crowns
            c = _at(rwy, rng.uniform(s0 - 2500, s1 + 2500), rng.choice([-1, 1]) * rng.uniform(700, 2500))
            n = int(rng.integers(3, 6))
            for i in range(n):
                for j in range(n):
                    p = c + np.array([i * 22.0, j * 22.0, 0.0]) + np.append(rng.normal(0, 4, 2), 0.0)
                    g = rng.uniform(0.5, 0.9)
                    solids.append(box(p, np.array([24.0, 24.0, rng.uniform(12, 20)]), yaw,
                                      (0.04 * g, 0.09 * g, 0.035 * g), SurfaceId.TREE))
    if airport.buildings:
        for _ in range(n_town):  # a village: rows of small houses, well clear of the approach
            c = _at(rwy, rng.uniform(s0, s1), rng.choice([-1, 1]) * rng.uniform(900, 2500))
            for i in range(int(rng.integers(3, 6))):
                for j in range(int(rng.integers(2, 5))):
                    p = c + np.array([i * 25.0, j * 30.0, 0.0])
                    roof = rng.uniform(0.5, 1.0)
                    solids.append(box(p, np.array([12.0, 9.0, rng.uniform(5, 8)]), yaw + 0.1 * rng.normal(),
                                      (0.35 * roof, 0.18 * roof, 0.14 * roof), SurfaceId.BUILDING))
    return solids


def surroundings(airport: Airport, rng: np.random.Generator) -> Surroundings:
    size = airport_size(airport)
    built = {"strip": _strip, "regional": _regional, "large": _large}[size](airport, rng)
    return Surroundings(built.pavements, built.solids + land_patches(airport, rng), built.served_ends)
