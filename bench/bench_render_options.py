"""What the sky and sensor options cost: the renderer's frame rate with each one on, against the
plain 1280x720 frame (budget: >= 30 fps on one core, llvmpipe).

The same scene as ``bench_render`` (EGFD 17 from 3 km on a 3 deg path, clear air so the sky and
clouds are in view), one option at a time. Run with ``python -m bench render_options``; on a shared
machine take the best of several runs.
"""

from __future__ import annotations

import os
import time

from bench.common import Figure, median_time, pin_one_core
from scenes.geometry import approach_pose
from scenes.renderer import Renderer
from scenes.types import Airport, CameraIntrinsics, CameraModel, RunwayGeometry, Weather

RUNWAY = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)
AIRPORT = Airport("EGFD", RUNWAY, seed=1)
HD = CameraIntrinsics.from_fov(1280, 720, 60.0)
QVGA_FISHEYE = CameraIntrinsics.from_fov(320, 240, 110.0, model="fisheye")
CLEAR = Weather(visibility_m=20_000.0)

CASES = (  # name, intrinsics, weather, model
    ("1280x720 baseline (gradient sky)", HD, CLEAR, CameraModel()),
    ("1280x720 Preetham sky (T=3)", HD, Weather(visibility_m=20_000.0, turbidity=3.0), CameraModel()),
    ("1280x720 Preetham + broken clouds", HD, Weather(visibility_m=20_000.0, turbidity=3.0, clouds="broken"),
     CameraModel()),
    ("1280x720 Preetham + cumulus", HD, Weather(visibility_m=20_000.0, turbidity=3.0, clouds="cumulus"),
     CameraModel()),
    ("1280x720 fisheye (110 deg, k=0)", CameraIntrinsics.from_fov(1280, 720, 110.0, model="fisheye"), CLEAR,
     CameraModel()),
    ("1280x720 grey", HD, CLEAR, CameraModel(sensor="grey")),
    ("1280x720 jpeg:60", HD, CLEAR, CameraModel(compression="jpeg:60")),
    ("1280x720 h264:4000", HD, CLEAR, CameraModel(compression="h264:4000")),
    ("1280x720 windscreen, dry", HD, CLEAR, CameraModel(windscreen=True)),
    ("1280x720 windscreen, rain 0.6 + wiper", HD, Weather(visibility_m=8000.0, rain=0.6),
     CameraModel(windscreen=True, wiper_phase=0.3)),
    ("1280x720 rain 0.6, no windscreen", HD, Weather(visibility_m=8000.0, rain=0.6), CameraModel()),
    ("320x240 fisheye grey, drawn 3x (960x720) + h264:400", QVGA_FISHEYE, CLEAR,
     CameraModel(supersample=3, sensor="grey", compression="h264:400")),
)


def _cpu_ms(fn, repeat: int = 15) -> float:
    """CPU time of this process per call (llvmpipe's threads included), in ms: on a shared machine
    far steadier than the wall clock, and on one otherwise idle core the same."""
    t0 = time.process_time()
    for _ in range(repeat):
        fn()
    return (time.process_time() - t0) / repeat * 1e3


def run() -> list[Figure]:
    figures = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    with Renderer() as r:
        pose = approach_pose(RUNWAY, 3000.0, 3.0, pitch_deg=3.0)
        for name, intr, weather, model in CASES:
            def draw(intr=intr, weather=weather, model=model):
                return r.draw(AIRPORT, pose, intr, weather, model, seed=1)
            t = median_time(draw, repeat=15, warmup=3)
            cpu = _cpu_ms(draw)
            figures.append(Figure(name, 1.0 / t, "fps", ">= 30 fps",
                                  note=f"CPU {cpu:.1f} ms/frame ({1e3 / cpu:.0f} fps on an idle core); "
                                  f"load average {load:.2f} at start"))
    return figures


if __name__ == "__main__":
    pin_one_core()
    for f in run():
        print(f"{f.name:55s} {f.value:6.1f} {f.unit} wall  {f.note}")
