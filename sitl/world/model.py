"""The world of a run: the landing runway from real data, its local ENU frame and runway frame.

Frames (names carry them everywhere else):
- geodetic: WGS84 latitude/longitude (deg) and altitude above mean sea level (m). We treat the
  ellipsoid height as MSL: the geoid offset is constant over an approach and cancels out, since
  JSBSim, the runway and the mission all use the same number.
- ENU: x east, y north, z up (m), origin at the landing threshold on the runway surface.
- runway: along-track (m, positive in the landing direction from the threshold), cross-track
  (m, positive to the right of the centreline when looking along the landing direction), height
  above the threshold (m). Every touchdown metric is in this frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot_stub.geo import EnuFrame, bearing_deg
from sitl.config import paths
from sitl.errors import InputError
from sitl.world import runway_data as data
from sitl.world.surfaces import surface_info

DEFAULT_WIDTH_M = 30.0
DEFAULT_LENGTH_M = 1500.0


@dataclass(frozen=True)
class Runway:
    """The landing runway. ``threshold_*`` is the landing threshold (after any displacement)."""

    airport: str
    designator: str
    opposite_designator: str
    threshold_lat_deg: float
    threshold_lon_deg: float
    elevation_m: float
    heading_deg: float  # true heading of the landing direction
    length_m: float  # full paved length
    width_m: float
    displaced_threshold_m: float = 0.0
    surface: str = "asphalt"  # a kind of sitl.world.surfaces: asphalt, concrete, grass, gravel, dirt
    lighted: bool = False
    source: str = "ourairports"
    surface_code: str = ""  # the runway data's own code (e.g. "ASPH-P"), "" when not from the data
    assumptions: tuple[str, ...] = field(default=())

    @property
    def landing_distance_available_m(self) -> float:
        return self.length_m - self.displaced_threshold_m


class World:
    """A runway plus the frames anchored at its threshold."""

    def __init__(self, runway: Runway) -> None:
        self.runway = runway
        self.enu = EnuFrame(runway.threshold_lat_deg, runway.threshold_lon_deg, runway.elevation_m)
        psi = math.radians(runway.heading_deg)
        self._sin, self._cos = math.sin(psi), math.cos(psi)

    # ENU <-> runway frame -------------------------------------------------------------------
    def enu_to_runway(self, enu: np.ndarray) -> np.ndarray:
        """ENU (..., 3) -> runway frame (..., 3): along-track, cross-track (right), height."""
        enu = np.asarray(enu, dtype=float)
        e, n, u = enu[..., 0], enu[..., 1], enu[..., 2]
        along = e * self._sin + n * self._cos
        cross = e * self._cos - n * self._sin
        return np.stack([along, cross, u], axis=-1)

    def runway_to_enu(self, rwy: np.ndarray) -> np.ndarray:
        """Runway frame (..., 3) -> ENU (..., 3)."""
        rwy = np.asarray(rwy, dtype=float)
        a, c, h = rwy[..., 0], rwy[..., 1], rwy[..., 2]
        e = a * self._sin + c * self._cos
        n = a * self._cos - c * self._sin
        return np.stack([e, n, h], axis=-1)

    def geodetic_to_runway(self, lat_deg: float, lon_deg: float, alt_msl_m: float) -> np.ndarray:
        return self.enu_to_runway(self.enu.to_enu(lat_deg, lon_deg, alt_msl_m))

    def runway_to_geodetic(self, along_m: float, cross_m: float, height_m: float) -> tuple[float, float, float]:
        return self.enu.to_geodetic(self.runway_to_enu(np.array([along_m, cross_m, height_m])))

    def on_paved_surface(self, along_m: float, cross_m: float) -> bool:
        rw = self.runway
        return (-rw.displaced_threshold_m <= along_m <= rw.landing_distance_available_m) and abs(
            cross_m
        ) <= rw.width_m / 2.0


# Building runways ---------------------------------------------------------------------------


def runway_from_ourairports(icao: str, designator: str, source: str = "scenario") -> Runway:
    """The landing runway ``designator`` at airport ``icao`` from OurAirports' table."""
    records = data.airport_runways(icao)
    if not records:
        raise InputError(source, "airport", f"unknown airport '{icao}' (not in the runway data {data.data_dir()})")
    wanted = data.normalise_designator(designator)
    available: list[str] = []
    for rec in records:
        for end, other in ((rec.low, rec.high), (rec.high, rec.low)):
            available.append(end.ident)
            if data.normalise_designator(end.ident) == wanted:
                if surface_info(rec.surface).kind == "water":
                    raise InputError(
                        source,
                        "runway",
                        f"{icao.upper()} {end.ident} is a water runway (surface {rec.surface!r} in the runway "
                        "data): only land runways can be flown and drawn; choose another runway or airport",
                    )
                return _runway_from_record(icao.upper(), rec, end, other)
    raise InputError(
        source,
        "runway",
        f"runway '{designator}' not found at {icao.upper()}; available: {', '.join(sorted(available))}",
    )


def _runway_from_record(icao: str, rec: data.RunwayRecord, end: data.RunwayEnd, other: data.RunwayEnd) -> Runway:
    assumptions: list[str] = []
    # Heading from the geometry: the listed heading is missing for some rows and rounded in others.
    heading = bearing_deg(end.lat_deg, end.lon_deg, other.lat_deg, other.lon_deg)
    end_frame = EnuFrame(end.lat_deg, end.lon_deg, 0.0)
    between = float(np.linalg.norm(end_frame.to_enu(other.lat_deg, other.lon_deg, 0.0)[:2]))
    length = rec.length_ft * data.FT if rec.length_ft else between
    if not rec.length_ft:
        assumptions.append("length taken from the distance between the runway ends")
    if rec.width_ft:
        width = rec.width_ft * data.FT
    else:
        width = DEFAULT_WIDTH_M
        assumptions.append(f"width assumed {DEFAULT_WIDTH_M:.0f} m")
    if end.elevation_ft is not None:
        elevation = end.elevation_ft * data.FT
    elif other.elevation_ft is not None:
        elevation = other.elevation_ft * data.FT
        assumptions.append(f"elevation taken from the opposite end {other.ident}")
    else:
        elevation = 0.0
        assumptions.append("elevation unknown, assumed 0 m MSL")
    displaced = end.displaced_threshold_ft * data.FT
    psi = math.radians(heading)
    # OurAirports' end coordinates are the physical ends; the landing threshold is displaced
    # along the runway from there.
    lat, lon, _ = end_frame.to_geodetic(np.array([displaced * math.sin(psi), displaced * math.cos(psi), 0.0]))
    return Runway(
        airport=icao,
        designator=end.ident,
        opposite_designator=other.ident,
        threshold_lat_deg=lat,
        threshold_lon_deg=lon,
        elevation_m=elevation,
        heading_deg=heading,
        length_m=length,
        width_m=width,
        displaced_threshold_m=displaced,
        surface=_surface(rec.surface),
        lighted=rec.lighted,
        source="ourairports",
        surface_code=rec.surface,
        assumptions=tuple(assumptions),
    )


def _surface(code: str) -> str:
    """The surface kind of an OurAirports code (the table in sitl.world.surfaces)."""
    return surface_info(code).kind


def runway_from_approach(
    land_lat_deg: float,
    land_lon_deg: float,
    land_alt_m: float,
    prev_lat_deg: float,
    prev_lon_deg: float,
    aim_point_m: float,
    *,
    name: str = "MISSION",
    width_m: float = DEFAULT_WIDTH_M,
    length_m: float = DEFAULT_LENGTH_M,
) -> Runway:
    """A runway implied by a mission's final approach: the NAV_LAND point is the aim point and the
    leg before it gives the landing direction. For missions written for fields not in the data."""
    heading = bearing_deg(prev_lat_deg, prev_lon_deg, land_lat_deg, land_lon_deg)
    psi = math.radians(heading)
    frame = EnuFrame(land_lat_deg, land_lon_deg, land_alt_m)
    lat, lon, _ = frame.to_geodetic(np.array([-aim_point_m * math.sin(psi), -aim_point_m * math.cos(psi), 0.0]))
    number = round(heading / 10.0) % 36 or 36
    opposite = (number + 18 - 1) % 36 + 1
    return Runway(
        airport=name,
        designator=f"{number:02d}",
        opposite_designator=f"{opposite:02d}",
        threshold_lat_deg=lat,
        threshold_lon_deg=lon,
        elevation_m=land_alt_m,
        heading_deg=heading,
        length_m=length_m,
        width_m=width_m,
        source="mission",
        assumptions=(
            f"runway derived from the mission's final approach: {width_m:.0f} m wide, "
            f"{length_m:.0f} m long, threshold {aim_point_m:.0f} m before the NAV_LAND point",
        ),
    )


def describe(runway: Runway) -> str:
    return (
        f"{runway.airport} {runway.designator} ({runway.length_m:.0f} m x {runway.width_m:.0f} m, "
        f"heading {runway.heading_deg:.1f} T, elevation {runway.elevation_m:.1f} m)"
    )


def scenario_relative(path: str, scenario_file: Path) -> Path:
    """Resolve a path named in a scenario (see :func:`sitl.config.paths.resolve_relative`)."""
    return paths.resolve_relative(path, Path(scenario_file))
