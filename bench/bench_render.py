"""Renderer throughput: frames per second including readback to numpy.

Full scene (EGFD 17 with surroundings and lights off in daylight) in 3 km visibility fog, from
3 km out on a 3° path, through ``Renderer.draw`` (scene, MSAA resolve, readback, image model).
Run with ``python -m bench render``.
"""

from __future__ import annotations

import os

from bench.common import Figure, median_time
from scenes.geometry import approach_pose
from scenes.renderer import Renderer
from scenes.types import Airport, CameraIntrinsics, CameraModel, RunwayGeometry, Weather

RUNWAY = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)
AIRPORT = Airport("EGFD", RUNWAY, seed=1)
FOG = Weather(visibility_m=3000.0)

CASES = (  # name, size, MSAA samples, ids+depth, goal
    ("1280x720 fog, no AA", (1280, 720), 0, False, ">= 60 fps"),
    ("1280x720 fog, 2x MSAA", (1280, 720), 2, False, ">= 30 fps"),
    ("1280x720 fog, 4x MSAA", (1280, 720), 4, False, ">= 30 fps"),
    ("1280x720 fog, no AA, with ids+depth", (1280, 720), 0, True, ""),
    ("640x480 fog, no AA", (640, 480), 0, False, ">= 120 fps"),
    ("640x480 fog, 4x MSAA", (640, 480), 4, False, ""),
)


def run() -> list[Figure]:
    figures = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    with Renderer(os.environ.get("RUNWAY_SITL_GL_DEVICE") or "auto") as r:
        print(f"  GL device: {r.gl_renderer}")
        load_note = f"load average {load:.2f} at start; {r.gl_renderer}"
        pose = approach_pose(RUNWAY, 3000.0, 3.0)
        for name, (w, h), samples, truth, goal in CASES:
            intr = CameraIntrinsics.from_fov(w, h, 60.0)
            model = CameraModel(msaa_samples=samples)
            t = median_time(
                lambda intr=intr, model=model, truth=truth: r.draw(
                    AIRPORT, pose, intr, FOG, model, ids=truth, depth=truth
                ),
                repeat=15,
                warmup=3,
            )
            figures.append(Figure(name, 1.0 / t, "fps", goal, note=load_note))
    return figures
