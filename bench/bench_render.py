"""Renderer throughput: frames per second including readback to numpy.

Full scene (EGFD 17 with surroundings and lights off in daylight) in 3 km visibility fog, from
3 km out on a 3° path, through ``Renderer.draw`` (scene, MSAA resolve, readback, image model).
The terrain cases draw the same runway in a valley (ridges 1,500 m high 5 km to each side,
a lake, a 60 m grid over ±24 km, the mesh to the horizon) in clear air: 3 km out, and 8 km
out with the lake 1-3 km ahead (the water's shading and the widest view of the valley floor); and
an island runway in the sea, 5 km out over open water.
Run with ``python -m bench render``.
"""

from __future__ import annotations

import multiprocessing
import os

import numpy as np

from bench.common import Figure, median_time, pin_one_core
from scenes.geometry import approach_pose
from scenes.renderer import Renderer
from scenes.types import Airport, CameraIntrinsics, CameraModel, RunwayGeometry, TerrainGrid, Weather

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


TERRAIN_CASES = (  # name, size, MSAA samples, goal
    ("1280x720 valley terrain to the horizon, no AA", (1280, 720), 0, ">= 30 fps"),
    ("640x360 valley terrain to the horizon, no AA", (640, 360), 0, ""),
)


def valley_terrain(rwy: RunwayGeometry = RUNWAY, spacing_m: float = 60.0, half_m: float = 24_000.0) -> TerrainGrid:
    """Ridges 1,500 m high 5 km either side of the runway's axis, rough slopes, a lake to one side."""
    e = np.arange(-half_m, half_m + spacing_m, spacing_m)
    ee, nn = np.meshgrid(e, e)
    across = ee * rwy.right_enu[0] + nn * rwy.right_enu[1]
    along = ee * rwy.axis_enu[0] + nn * rwy.axis_enu[1]
    rough = 0.5 + 0.25 * np.sin(ee / 700.0) * np.cos(nn / 900.0) + 0.25 * np.sin((ee + nn) / 310.0)
    wall = np.clip((np.abs(across) - 1500.0) / 3500.0, 0.0, 1.0)
    h = (wall * wall * (3 - 2 * wall)) * (1100.0 + 400.0 * rough)
    lake = (np.hypot(across + 1200.0, along + 6000.0) < 900.0)
    return TerrainGrid(np.where(lake, 0.0, h).astype(np.float32), -half_m, -half_m, spacing_m, water=lake)


def island_terrain(rwy: RunwayGeometry = RUNWAY, spacing_m: float = 40.0, half_m: float = 12_000.0) -> TerrainGrid:
    """An island 2.5 km round the runway's middle, flat at its level but for a 150 m hill, in a sea
    3 m below it: the approach comes in over open water."""
    e = np.arange(-half_m, half_m + spacing_m, spacing_m)
    ee, nn = np.meshgrid(e, e)
    c = rwy.to_enu(np.array(rwy.length_m / 2), np.array(0.0))
    land = np.hypot(ee - c[0], nn - c[1]) < 2500.0
    hill = 150.0 * np.exp(-(np.hypot(ee - c[0] - 1200.0, nn - c[1]) / 500.0) ** 2)
    return TerrainGrid(np.where(land, hill, -3.0).astype(np.float32), -half_m, -half_m, spacing_m, water=~land)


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
        valley = Airport("EGFD", RUNWAY, seed=1, terrain=valley_terrain())
        for name, (w, h), samples, goal in TERRAIN_CASES:
            intr = CameraIntrinsics.from_fov(w, h, 60.0)
            model = CameraModel(msaa_samples=samples)
            t = median_time(lambda intr=intr, model=model: r.draw(valley, pose, intr, Weather(), model),
                            repeat=15, warmup=3)
            figures.append(Figure(name, 1.0 / t, "fps", goal, note=load_note))
    # The same 1280x720 frames on one core, as a sweep worker draws them: in a process of its own
    # pinned to one core, with one llvmpipe render thread (LP_NUM_THREADS=1, which llvmpipe reads
    # when the context is made). The figures above use every core llvmpipe's threads can have.
    ctx = multiprocessing.get_context("spawn")
    saved = os.environ.get("LP_NUM_THREADS")
    os.environ["LP_NUM_THREADS"] = "1"
    try:
        with ctx.Pool(1) as pool:
            figures += pool.apply(_one_core_figures)
    finally:
        if saved is None:
            os.environ.pop("LP_NUM_THREADS", None)
        else:
            os.environ["LP_NUM_THREADS"] = saved
    return figures


def _one_core_figures() -> list[Figure]:
    pin_one_core()
    figures = []
    with Renderer(os.environ.get("RUNWAY_SITL_GL_DEVICE") or "auto") as r:
        intr = CameraIntrinsics.from_fov(1280, 720, 60.0)
        pose, far = approach_pose(RUNWAY, 3000.0, 3.0), approach_pose(RUNWAY, 8000.0, 3.0)
        valley = Airport("EGFD", RUNWAY, seed=1, terrain=valley_terrain())
        island = Airport("EGFD", RUNWAY, seed=1, terrain=island_terrain())
        for name, airport, weather, at in (
                ("1280x720 fog, no AA, one core", AIRPORT, FOG, pose),
                ("1280x720 valley terrain to the horizon, no AA, one core", valley, Weather(), pose),
                ("1280x720 valley terrain 8 km out over the lake, no AA, one core", valley, Weather(), far),
                ("1280x720 island runway 5 km out over the sea, no AA, one core", island, Weather(),
                 approach_pose(RUNWAY, 5000.0, 3.0))):
            t = min(median_time(lambda a=airport, w=weather, p=at: r.draw(a, p, intr, w), repeat=9, warmup=2)
                    for _ in range(3))
            figures.append(Figure(name, 1.0 / t, "fps", ">= 30 fps",
                                  note=f"best of 3 medians; LP_NUM_THREADS=1; {r.gl_renderer}"))
    return figures
