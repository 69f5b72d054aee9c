"""Flight dynamics plus autopilot, no camera: real-time factor on one core (goal >= 100x), and the
approach matrix quoted in the README (4-10 deg, calm and 10 kt crosswind with light turbulence)."""

from __future__ import annotations

import time

from bench.common import Figure, pin_one_core
from sitl.sim.closed_loop import fly
from sitl.sim.flight import FlightModel
from sitl.sim.runner import execute
from sitl.world.setup import prepare

WINDY = {"wind.crosswind_kt": 10.0, "wind.turbulence": "light"}


def run() -> list[Figure]:
    pin_one_core()
    figures = []
    fm = FlightModel()
    fm.initialise_airborne(52.8, -4.13, 400.0, 6.0, 170.0, 22.0, -6.0, 1.0, seed=1)
    t0 = time.perf_counter()
    for _ in range(120 * 60):
        fm.step()
    figures.append(Figure("JSBSim alone (ultra, 120 Hz), real-time factor", 60.0 / (time.perf_counter() - t0), "x"))
    for label, ov in [("default 6 deg approach, calm", {}),
                      ("10 deg, 10 kt crosswind, light turbulence", {"approach.glideslope_deg": 10.0} | WINDY)]:
        best = max(execute(prepare("flight-only", ov)).stats.real_time_factor for _ in range(3))
        figures.append(Figure(f"JSBSim + autopilot + monitors, {label}", best, "x", goal=">= 100x"))
    for gs in (4.0, 6.0, 8.0, 10.0):
        for wind_label, ov in (("calm", {}), ("xwind10-light", WINDY)):
            r = fly(prepare("flight-only", {"approach.glideslope_deg": gs} | ov)).result.to_dict()
            td = r["touchdown"] or {}
            tag = f"{gs:.0f}deg {wind_label}"
            figures += [
                Figure(f"{tag}: glide path deviation RMS", r["glideslope"]["deviation_deg_rms"], "deg", goal="< 0.5"),
                Figure(f"{tag}: touchdown along-track", td.get("along_track_m", float("nan")), "m"),
                Figure(f"{tag}: touchdown cross-track", td.get("cross_track_m", float("nan")), "m", goal="< width/4"),
                Figure(f"{tag}: sink rate at touchdown", td.get("sink_rate_m_s", float("nan")), "m/s", goal="< 3"),
            ]
    return figures
