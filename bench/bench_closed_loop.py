"""Lockstep with camera and vision: real-time factor at 640x480 and 1280x720 (goal >= 2x at
1280x720 on one core) with the cost of each stage per camera frame, llvmpipe's cheapest 720p
frame, and live mode at 1280x720 and 640x480, 30 fps: the simulator's lag behind the wall clock,
frames streamed and received over RTP, render-to-result latency.

The approach starts 1500 m out with the camera and vision on from there (vision.start_distance_m),
clear weather, Canny edges, SURF references.

Stages (wall time per camera frame, mean over the run): ``render`` is ``Renderer.draw`` (the GL
work llvmpipe does, the readback and the image model), of which ``image model`` is
``scenes.camera.apply_image_model``; ``truth`` the ground truth; ``vision`` the onboard computer
on the frame (colour conversion, pipeline, MAVLink), of which ``re-detection`` is the feature
matching (``vision.roi``); ``rest`` is everything else in the loop (JSBSim, autopilot, MAVLink).
``LOCKSTEP_ONLY=1`` in the environment skips the live part.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bench.common import Figure, pin_one_core, unpin
from sitl.sim.closed_loop import fly
from sitl.world.setup import prepare


def _overrides(w: int, h: int, fps: float) -> dict:
    return {"vision.enabled": True, "camera.width_px": w, "camera.height_px": h, "camera.fps": fps,
            "approach.start_distance_m": 1500.0, "vision.start_distance_m": 1500.0}


@contextmanager
def stage_timer() -> Iterator[dict[str, float]]:
    """Seconds spent in each stage while the block runs (the functions are wrapped, then restored)."""
    import scenes.renderer as renderer
    import sitl.bridges.frames as frames
    import sitl.bridges.vision_seat as seat
    import vision.roi as roi

    spent: dict[str, float] = defaultdict(float)
    targets = [(renderer.Renderer, "draw", "render"), (renderer.camera_model, "apply_image_model", "image model"),
               (frames, "runway_truth", "truth"), (seat.VisionSeat, "on_frame", "vision"),
               (roi.RoiDetector, "detect", "re-detection")]
    saved = [(obj, name, getattr(obj, name)) for obj, name, _ in targets]

    def timed(fn, stage):
        def run(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[stage] += time.perf_counter() - t0
        return run

    for (obj, name, stage), (_, _, fn) in zip(targets, saved, strict=True):
        setattr(obj, name, timed(fn, stage))
    try:
        yield spent
    finally:
        for obj, name, fn in saved:
            setattr(obj, name, fn)


def llvmpipe_floor_ms(width: int = 1280, height: int = 720, repeats: int = 60) -> float:
    """Wall time of the cheapest frame llvmpipe can give at this size: clear colour and depth, one
    full-screen triangle of a constant-colour shader with the depth test on, read back as RGB.
    Any scene costs at least this; the budget at 2x real time and 30 fps is 16.7 ms for everything."""
    import moderngl
    import numpy as np

    ctx = moderngl.create_standalone_context(backend="egl")
    try:
        fbo = ctx.framebuffer([ctx.texture((width, height), 4)], ctx.depth_renderbuffer((width, height)))
        prog = ctx.program(vertex_shader="#version 330\nin vec2 p; void main() { gl_Position = vec4(p, 0.5, 1.0); }",
                           fragment_shader="#version 330\nout vec4 o; void main() { o = vec4(0.5); }")
        tri = ctx.buffer(np.array([[-1, -1], [3, -1], [-1, 3]], "f4").tobytes())
        vao = ctx.vertex_array(prog, [(tri, "2f", "p")])
        buf = np.empty((height, width, 3), np.uint8)
        ctx.enable(moderngl.DEPTH_TEST)

        def frame() -> None:
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            vao.render()
            fbo.read_into(buf, components=3)

        frame()
        t0 = time.perf_counter()
        for _ in range(repeats):
            frame()
        return (time.perf_counter() - t0) / repeats * 1e3
    finally:
        ctx.release()


def run() -> list[Figure]:
    figures = []
    pin_one_core()
    import cv2

    cv2.setNumThreads(1)
    figures.append(Figure("llvmpipe floor 1280x720, one core: clear + one flat full-screen triangle + read back",
                          llvmpipe_floor_ms(), "ms", note="the least any 720p frame costs to render here"))
    for w, h in ((640, 480), (1280, 720)):
        prep = prepare("flight-only", _overrides(w, h, 30.0))
        fly(prep)  # warm-up: builds and caches the reference bank, compiles shaders
        with stage_timer() as spent:
            flown = fly(prep)
        stats = flown.output.stats
        figures.append(Figure(f"lockstep, camera + vision, {w}x{h} 30 fps, one core", stats.real_time_factor, "x",
                              goal=">= 2x" if w == 1280 else ""))
        n = max(flown.recorder.count, 1)
        per_frame = {k: v / n * 1e3 for k, v in spent.items()}
        per_frame["rest"] = stats.wall_s / n * 1e3 - per_frame["render"] - per_frame["truth"] - per_frame["vision"]
        for stage in ("render", "image model", "truth", "vision", "re-detection", "rest"):
            figures.append(Figure(f"  {w}x{h} per frame: {stage}", per_frame.get(stage, 0.0), "ms",
                                  note=f"mean over {n} frames"))
        ms = [d.timings_ms.get("total", 0.0) for d in flown.seat.onboard.detections if d.timings_ms]
        if ms:
            figures.append(Figure(f"vision per frame {w}x{h}, median", statistics.median(ms), "ms"))
    if os.environ.get("LOCKSTEP_ONLY"):
        return figures

    # Live mode is two processes on this 2-core machine: undo the one-core pinning first (the
    # onboard process inherits this affinity) and give OpenCV its threads back.
    unpin()  # every thread: the shared renderer's llvmpipe threads were started under the pin
    cv2.setNumThreads(-1)
    for k, (w, h) in enumerate(((1280, 720), (640, 480))):
        figures += _live_figures(w, h, 14590 + 2 * k, 5660 + 2 * k)
    return figures


def _live_figures(w: int, h: int, mavlink_port: int, video_port: int) -> list[Figure]:
    """One live approach at w x h, 30 fps: the simulator's pacing, the frames across the process
    boundary and the render-to-result latency."""
    from sitl.sim.live import run_live

    figures = []
    tag = f"live {w}x{h} 30 fps"
    with tempfile.TemporaryDirectory() as tmp:
        prep = prepare("flight-only", _overrides(w, h, 30.0))
        lr = run_live(prep, Path(tmp) / "live", mavlink_port=mavlink_port, video_port=video_port)
    figures.append(Figure(f"{tag}: real-time factor of the simulator", lr.flown.output.stats.real_time_factor, "x",
                          goal="1.0 (keeps real time)" if w == 1280 else ""))
    pacing = lr.flown.result.to_dict().get("pacing", {})
    for k, label in (("lag_s_median", "median"), ("lag_s_p99", "p99"), ("lag_s_max", "max"),
                     ("lag_s_final", "at the end")):
        if k in pacing:
            figures.append(Figure(f"{tag}: lag behind the wall clock, {label}", pacing[k] * 1e3, "ms",
                                  note=f"over {pacing['ticks']} autopilot ticks"))
    if lr.encode_ms_median is not None:
        figures.append(Figure(f"{tag}: encode+send per frame (encoder thread, wall), median", lr.encode_ms_median,
                              "ms"))
    lat = lr.latency_summary()
    figures.append(Figure(f"{tag}: frames streamed", lr.frames_sent, "frames"))
    figures.append(Figure(f"{tag}: frames streamed while the onboard process listened",
                          lat["frames_streamed_while_listening"], "frames",
                          note="it leaves after touchdown: the rollout is streamed to nobody"))
    figures.append(Figure(f"{tag}: of those, frames lost or dropped", lat["frames_lost"], "frames",
                          goal="0: no drops" if w == 1280 else ""))
    figures.append(Figure(f"{tag}: frames the pipeline ran on (landing phase)", lat["frames_processed"], "frames"))
    for k in ("median", "p99", "max"):
        v = lat[f"render_to_result_ms_{k}"]
        if v is not None:
            figures.append(Figure(f"{tag}: render start -> vision result, {k}", v, "ms",
                                  note="CLOCK_MONOTONIC across the two processes"))
    return figures
