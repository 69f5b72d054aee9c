"""Lockstep with camera and vision: real-time factor at 640x480 and 1280x720 (goal >= 2x at
1280x720 on one core), and live mode: frames streamed and received over RTP at 1280x720, 30 fps.

The approach starts 1500 m out with the camera and vision on from there (vision.start_distance_m),
clear weather, Canny edges, SURF references."""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

from bench.common import Figure, pin_one_core
from sitl.closed_loop import fly
from sitl.runner import prepare


def _overrides(w: int, h: int, fps: float) -> dict:
    return {"vision.enabled": True, "camera.width_px": w, "camera.height_px": h, "camera.fps": fps,
            "approach.start_distance_m": 1500.0, "vision.start_distance_m": 1500.0}


def run() -> list[Figure]:
    figures = []
    pin_one_core()
    import cv2

    cv2.setNumThreads(1)
    for w, h in ((640, 480), (1280, 720)):
        prep = prepare("scenarios/default.yaml", _overrides(w, h, 30.0))
        fly(prep)  # warm-up: builds and caches the reference bank, compiles shaders
        flown = fly(prep)
        stats = flown.output.stats
        figures.append(Figure(f"lockstep, camera + vision, {w}x{h} 30 fps, one core", stats.real_time_factor, "x",
                              goal=">= 2x" if w == 1280 else ""))
        ms = [d.timings_ms.get("total", 0.0) for d in flown.seat.onboard.detections if d.timings_ms]
        if ms:
            figures.append(Figure(f"vision per frame {w}x{h}, median", statistics.median(ms), "ms"))
    from sitl.live import run_live

    with tempfile.TemporaryDirectory() as tmp:
        prep = prepare("scenarios/default.yaml", _overrides(1280, 720, 30.0))
        lr = run_live(prep, Path(tmp) / "live", mavlink_port=14590, video_port=5660)
        counters = lr.onboard.get("counters", {}) if isinstance(lr.onboard, dict) else {}
        figures.append(Figure("live 1280x720 30 fps: frames streamed", lr.frames_sent, "frames"))
        figures.append(Figure("live 1280x720 30 fps: frames the onboard process decoded", counters.get("frames", 0),
                              "frames"))
        figures.append(Figure("live: real-time factor of the simulator", lr.flown.output.stats.real_time_factor, "x",
                              goal="1.0 (keeps real time)"))
        if lr.send_latency_ms_median is not None:
            figures.append(Figure("live: encode+send per frame, median", lr.send_latency_ms_median, "ms"))
    return figures
