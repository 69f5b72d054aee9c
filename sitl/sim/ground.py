"""The flight model on the scene's ground: JSBSim's terrain elevation follows the terrain grid
under the aircraft, and the lowest height above that terrain is watched for the result.

JSBSim holds one terrain elevation (``position/terrain-elevation-asl-ft``, its default ground
callback: a sphere at that height); gear contact, ``h-agl`` and the structure contacts are all
measured from it. Setting it before every step from the grid under the aircraft makes the ground
JSBSim sees the ground scenes/ draws. Only runs with a terrain grid install the hook, so flat runs
are unchanged to the byte.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot_stub.autopilot import Autopilot
from autopilot_stub.geo import WGS84_A, WGS84_E2, enu_rotation, geodetic_to_ecef
from autopilot_stub.guidance import Phase
from autopilot_stub.state import AircraftState, Controls
from sitl.sim.flight import FT, FlightModel
from sitl.world.model import World
from sitl.world.terrain import Ground, airfield_rects

# While the aircraft is in these phases, or within this distance of a runway's pavement, its
# height above the ground is a landing's or a takeoff's, not a clearance: the last kilometre of a
# final approach comes down to the runway by design (105 m up at 1 km on a 6 deg path, 52 m on 3).
_NOT_CLEARANCE = frozenset({Phase.FLARE, Phase.ROLLOUT, Phase.LANDED, Phase.TAKEOFF})
CLEARANCE_FROM_RUNWAY_M = 1000.0


class FloatEnu:
    """The world's ENU frame in plain floats, horizontal part: numpy's per-call overhead on
    3-vectors would cost more than the JSBSim step itself at 120 Hz."""

    def __init__(self, world: World) -> None:
        enu = world.enu
        self._origin = [float(v) for v in geodetic_to_ecef(enu.lat0_deg, enu.lon0_deg, enu.alt0_m)]
        self._rot = [[float(v) for v in row] for row in enu_rotation(enu.lat0_deg, enu.lon0_deg)[:2]]
        self._alt_m = world.runway.elevation_m

    def __call__(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(east, north) of a point at the runway's elevation (as ``World.enu.to_enu``)."""
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        sin_lat, cos_lat = math.sin(lat), math.cos(lat)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        r = (n + self._alt_m) * cos_lat
        o = self._origin
        dx, dy = r * math.cos(lon) - o[0], r * math.sin(lon) - o[1]
        dz = (n * (1.0 - WGS84_E2) + self._alt_m) * sin_lat - o[2]
        re, rn = self._rot
        return re[0] * dx + re[1] * dy + re[2] * dz, rn[0] * dx + rn[1] * dy + rn[2] * dz


class TerrainUnderAircraft:
    """FDM hook: before the next step, JSBSim's terrain elevation is the grid's under the aircraft."""

    def __init__(self, world: World, ground: Ground) -> None:
        self.world, self.ground = world, ground
        self.enu_m = FloatEnu(world)
        self._nodes: tuple | None = None

    def elevation_msl_m(self, lat_deg: float, lon_deg: float) -> float:
        return self.ground.elevation_msl_m(*self.enu_m(lat_deg, lon_deg))

    def __call__(self, fm: FlightModel) -> None:
        nodes = self._nodes
        if nodes is None or nodes[0] is not fm:
            pm = fm.fdm.get_property_manager()  # property nodes: 20x faster than fdm["name"] lookups
            nodes = self._nodes = (fm, pm.get_node("position/lat-geod-deg"), pm.get_node("position/long-gc-deg"),
                                   pm.get_node("position/terrain-elevation-asl-ft"))
        _, lat, lon, terrain = nodes
        elevation = self.elevation_msl_m(lat.get_double_value(), lon.get_double_value())
        terrain.set_double_value(elevation / FT)
        fm.terrain_elevation_m = elevation


@dataclass
class Clearance:
    """The lowest height of the wheels above the terrain, outside a takeoff or a landing's last
    phases, more than ``CLEARANCE_FROM_RUNWAY_M`` from every runway or anywhere after a go-around:
    overall and after the go-around."""

    min_m: float | None = None
    time_s: float | None = None
    along_m: float | None = None
    cross_m: float | None = None
    phase: str | None = None
    min_after_go_around_m: float | None = None
    samples: int = 0

    def as_dict(self) -> dict:
        def r(v: float | None) -> float | None:
            return None if v is None else round(v, 3)

        return {"min_clearance_m": r(self.min_m), "at_time_s": r(self.time_s), "along_track_m": r(self.along_m),
                "cross_track_m": r(self.cross_m), "phase": self.phase,
                "min_clearance_after_go_around_m": r(self.min_after_go_around_m), "samples": self.samples}


class ClearanceWatch:
    """Autopilot-rate hook filling a :class:`Clearance` (the height above ground is JSBSim's, so
    with :class:`TerrainUnderAircraft` it is above the grid)."""

    def __init__(self, world: World, ground: Ground | None, autopilot: Autopilot) -> None:
        self.world, self.ground, self.autopilot = world, ground, autopilot
        self.rects = ground.airfield if ground is not None else airfield_rects(world)
        self.enu_m = FloatEnu(world)
        self.clearance = Clearance()
        self._went_around = False

    def __call__(self, s: AircraftState, c: Controls) -> None:
        phase = self.autopilot.phase
        if phase is Phase.GO_AROUND:
            self._went_around = True
        if s.on_ground or phase in _NOT_CLEARANCE or not math.isfinite(s.height_agl_m):
            return
        e, n = self.enu_m(s.lat_deg, s.lon_deg)
        # After a go-around every airborne moment counts: the climb-out over the runway is not by design.
        if not self._went_around and not counts_for_clearance(self.rects, e, n):
            return
        h = s.height_agl_m
        cl = self.clearance
        cl.samples += 1
        if cl.min_m is None or h < cl.min_m:
            rwy = self.world.enu_to_runway([e, n, 0.0])
            cl.min_m, cl.time_s, cl.along_m, cl.cross_m, cl.phase = h, s.time_s, float(rwy[0]), float(rwy[1]), \
                phase.value
        if self._went_around and (cl.min_after_go_around_m is None or h < cl.min_after_go_around_m):
            cl.min_after_go_around_m = h


def counts_for_clearance(rects: tuple, east_m: float, north_m: float) -> bool:
    """Whether a point is far enough from the runways for its height to count as clearance
    (``terrain.airfield_distance_m`` for one point, in plain floats: it runs at 50 Hz)."""
    for r in rects:
        de, dn = east_m - r.centre_e, north_m - r.centre_n
        along = max(abs(de * r.axis_e + dn * r.axis_n) - r.half_length_m, 0.0)
        cross = max(abs(de * r.axis_n - dn * r.axis_e) - r.half_width_m, 0.0)
        if along * along + cross * cross <= CLEARANCE_FROM_RUNWAY_M * CLEARANCE_FROM_RUNWAY_M:
            return False
    return True
