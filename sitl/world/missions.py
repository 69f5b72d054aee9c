"""Missions the hall generates for a scenario, written as QGC WPL 110 so users can open them in a
ground station. The map offset of the scenario goes in here: the autopilot flies the mission it is
given, so a mission built from a shifted runway is exactly a flight controller with a map error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from autopilot_stub import mission as ms
from sitl.config.scenario import Approach
from sitl.world.model import Runway, World, runway_from_approach


def approach_mission(world: World, approach: Approach) -> ms.Mission:
    """Home at the threshold; the approach fix on the extended centreline at the start distance
    and on the glide path; DO_LAND_START; NAV_LAND at the aim point (where the glide path meets
    the runway), with the missed-approach height as the abort altitude."""
    rw = world.runway
    off = approach.map_offset
    tan_gs = math.tan(math.radians(approach.glideslope_deg))
    # Believed positions: true runway-frame points shifted by the map error.
    aim_along = approach.aim_point_m + off.longitudinal_m
    fix_along = -approach.start_distance_m + off.longitudinal_m
    fix_height = (approach.start_distance_m + approach.aim_point_m) * tan_gs
    home = world.runway_to_geodetic(0.0, 0.0, 0.0)
    fix = world.runway_to_geodetic(fix_along, off.lateral_m, 0.0)
    land = world.runway_to_geodetic(aim_along, off.lateral_m, 0.0)
    rel = ms.FRAME_RELATIVE
    items = [
        ms.MissionItem(
            0, ms.NAV_WAYPOINT, ms.FRAME_GLOBAL, 1, 1, lat_deg=home[0], lon_deg=home[1], alt_m=rw.elevation_m
        ),
        ms.MissionItem(1, ms.NAV_WAYPOINT, rel, lat_deg=fix[0], lon_deg=fix[1], alt_m=round(fix_height, 2)),
        ms.MissionItem(2, ms.DO_LAND_START, ms.FRAME_MISSION),
        ms.MissionItem(
            3, ms.NAV_LAND, rel, param1=approach.missed_approach_height_m,
            lat_deg=land[0], lon_deg=land[1], alt_m=0.0,
        ),
    ]
    return ms.Mission(tuple(items))


def runway_from_mission(mission: ms.Mission, aim_point_m: float, name: str = "MISSION") -> Runway:
    """The runway a mission implies when the scenario names none: at the NAV_LAND point (the aim
    point), in the direction of the leg into it, on flat terrain at home's elevation.

    Home (item 0) is where the aircraft stands before the takeoff, so its altitude is the ground's;
    relative altitudes are above it. The NAV_LAND altitude, in its frame, is where the mission
    puts the landing point: when that is not the ground (a non-zero relative altitude), it is
    recorded as an assumption rather than lifting the runway into the air. Raises MissionError
    when there is no NAV_LAND."""
    land = mission.index_of(ms.NAV_LAND)
    if land is None:
        raise ms.MissionError(None, "no NAV_LAND item, and the scenario names no runway to derive one from")
    item = mission.items[land]
    prev = next((it for it in reversed(mission.items[1:land]) if it.is_nav and it.has_position
                 and it.command not in (ms.NAV_TAKEOFF, ms.NAV_RETURN_TO_LAUNCH)), mission.home)
    elevation = mission.home.alt_m
    runway = runway_from_approach(item.lat_deg, item.lon_deg, elevation, prev.lat_deg, prev.lon_deg,
                                  aim_point_m, name=name)
    land_msl = item.alt_msl_m(mission.home.alt_m, elevation)
    notes = [f"elevation {elevation:.1f} m from home (item 0): flat terrain"]
    if abs(land_msl - elevation) > 0.5:
        notes.append(f"NAV_LAND altitude {item.alt_m:g} m ({ms.frame_name(item.frame)}) is "
                     f"{land_msl - elevation:+.1f} m from the ground: the landing aims at the ground")
    return replace(runway, assumptions=runway.assumptions + tuple(notes))


def flat_terrain(elevation_m: float) -> Callable[[float, float], float]:
    """The terrain model for the autopilot's TERRAIN_ALT frames and landing: flat at the runway's
    elevation (the hook for a terrain model)."""

    def terrain(lat_deg: float, lon_deg: float) -> float:
        return elevation_m

    return terrain
