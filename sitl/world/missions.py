"""Missions the hall generates for a scenario, written as QGC WPL 110 so users can open them in a
ground station. The map offset of the scenario goes in here: the autopilot flies the mission it is
given, so a mission built from a shifted runway is exactly a flight controller with a map error.
"""

from __future__ import annotations

import math

from autopilot_stub import mission as ms
from sitl.config.scenario import Approach
from sitl.world.model import World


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
