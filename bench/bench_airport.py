"""What the runway furniture, lights and surroundings by airport size cost to render.

1280x720, no MSAA, one core (the renderer budget is >= 30 fps). Each scene is drawn as built and
with one part taken away (lamps out, no buildings), so the difference is that part's cost. The
large airport is KSEA-like: 16L (3627 x 46 m, CAT II lights) and a lighted parallel runway, with
terminals, parked aircraft and taxiway networks on both. Best of several medians: the machine is
shared, the figures are noisy. Run with ``python -m bench airport``.
"""

from __future__ import annotations

import os
from dataclasses import replace

from bench.common import Figure, median_time, set_affinity
from scenes.geometry import approach_pose
from scenes.renderer import Renderer
from scenes.types import Airport, CameraIntrinsics, RunwayGeometry, Weather

EGFD = Airport("EGFD", RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0), seed=1)
KSEA = Airport(
    "KSEA",
    RunwayGeometry("16L", "34R", 46.0, 3627.0, heading_deg=180.0, surface="concrete"),
    (RunwayGeometry("16R", "34L", 45.0, 2600.0, heading_deg=180.0, threshold_enu_m=(-1300.0, 200.0, 0.0)),),
    seed=3,
)
WEATHER = {"day": Weather(), "fog 3 km": Weather(visibility_m=3000.0), "night": Weather(night=True)}
CASES = (  # name, airport, weather, distance before the threshold
    ("EGFD regional, day, 3 km", EGFD, "day", 3000.0),
    ("EGFD regional, fog 3 km, 3 km", EGFD, "fog 3 km", 3000.0),
    ("EGFD regional, night, 1.5 km", EGFD, "night", 1500.0),
    ("KSEA large, day, 1.5 km", KSEA, "day", 1500.0),
    ("KSEA large, fog 3 km, 1.5 km", KSEA, "fog 3 km", 1500.0),
    ("KSEA large, night, 1.5 km", KSEA, "night", 1500.0),
)


def _fps(r: Renderer, airport: Airport, weather: Weather, distance: float, rounds: int = 3) -> float:
    intr = CameraIntrinsics.from_fov(1280, 720, 60.0)
    pose = approach_pose(airport.runway, distance, 3.0)
    best = min(median_time(lambda: r.draw(airport, pose, intr, weather), repeat=9, warmup=2) for _ in range(rounds))
    return 1.0 / best


def run() -> list[Figure]:
    set_affinity({min(os.sched_getaffinity(0))} if hasattr(os, "sched_getaffinity") else set())
    figures = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    with Renderer() as r:
        for name, airport, wname, distance in CASES:
            w = WEATHER[wname]
            fps = _fps(r, airport, w, distance)
            figures.append(Figure(name, fps, "fps", ">= 30 fps", note=f"load average {load:.2f} at start"))
            if wname != "day":
                out = _fps(r, replace(airport, lamps=False), w, distance)
                figures.append(Figure(f"{name}, lamps out", out, "fps", "", note="the lamps' cost is the difference"))
            else:
                bare = _fps(r, replace(airport, buildings=False), w, distance)
                figures.append(Figure(f"{name}, no buildings/aircraft", bare, "fps", "",
                                      note="buildings and parked aircraft cost the difference"))
    return figures
