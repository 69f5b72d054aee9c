"""Flight dynamics plus autopilot, no camera: real-time factor on one core (goal >= 100x)."""

from __future__ import annotations

import time

from bench.common import Figure, pin_one_core
from sitl.flight import FlightModel
from sitl.runner import execute, prepare


def _rtf(overrides: dict) -> float:
    out = execute(prepare("scenarios/default.yaml", overrides))
    return out.stats.real_time_factor


def run() -> list[Figure]:
    pin_one_core()
    figures = []
    fm = FlightModel()
    fm.initialise_airborne(52.8, -4.13, 400.0, 6.0, 170.0, 22.0, -6.0, 1.0, seed=1)
    steps = 120 * 60
    t0 = time.perf_counter()
    for _ in range(steps):
        fm.step()
    figures.append(Figure("JSBSim alone (ultra, 120 Hz), real-time factor", 60.0 / (time.perf_counter() - t0), "x"))
    for label, ov in [
        ("default 6 deg approach, calm", {}),
        ("10 deg approach, 10 kt crosswind, light turbulence", {"approach.glideslope_deg": 10.0, "wind.crosswind_kt": 10.0, "wind.turbulence": "light"}),
    ]:
        best = max(_rtf(ov) for _ in range(3))
        figures.append(Figure(f"JSBSim + autopilot + monitors, {label}", best, "x", goal=">= 100x"))
    return figures
