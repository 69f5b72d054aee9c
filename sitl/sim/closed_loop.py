"""One closed-loop run as users and sweeps get it: the flight, and when the scenario enables them,
the camera (rendered frames and their ground truth) and the vision module in the companion's seat.
The CLI's ``run``, the Python API, the sweeps and the closed-loop tests all go through ``fly``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from sitl.sim.judge import build_result
from sitl.sim.result import CameraInfo, RunResult
from sitl.sim.runner import FlightRecord, LiveOptions, execute
from sitl.world.setup import Prepared


@dataclass
class Flown:
    """A flown run: its result and what the run folder is written from."""

    record: FlightRecord
    result: RunResult | None = None  # None until judged (live mode judges after the onboard process ends)
    recorder: Any | None = None  # sitl.bridges.frames.FrameRecorder
    seat: Any | None = None  # sitl.bridges.vision_seat.VisionSeat
    video: Path | None = None  # the camera video (H.264), when asked for
    overlay: Path | None = None  # the vision overlay video, when asked for


def camera_on(prep: Prepared, video: bool = False, listening: bool = False) -> bool:
    sc = prep.scenario
    return sc.camera.enabled or sc.vision.enabled or video or listening


def fly(
    prep: Prepared,
    video_path: Path | None = None,
    tlog_path: Path | None = None,
    live: LiveOptions | None = None,
    keep_frames: bool = False,
    frame_listener: Callable | None = None,
    overlay_path: Path | None = None,
    stop_requested: Callable[[], str | None] | None = None,
    judge: bool = True,
) -> Flown:
    """Fly ``prep`` and judge it. ``frame_listener(time_s, frame, truth, state)`` also gets every
    rendered frame (live mode streams them to the onboard process); ``overlay_path``: write the
    vision module's overlay video there. With ``judge=False`` the result is left to
    :func:`judged` (live mode adds what the onboard process reported)."""
    sc = prep.scenario
    if not camera_on(prep, video_path is not None, frame_listener is not None):
        flown = Flown(execute(prep, tlog_path=tlog_path, live=live, stop_requested=stop_requested))
        return judged(prep, flown) if judge else flown
    from sitl.bridges.frames import FrameRecorder
    from sitl.bridges.renderer import shared_renderer

    recorder = FrameRecorder(prep.world, sc, shared_renderer(), video_path=video_path, keep_frames=keep_frames,
                             source=prep.source)
    seat_box: list = []
    factory = None
    hook = recorder
    if frame_listener is not None:
        recorder.add_listener(frame_listener)
    if sc.vision.enabled:
        from sitl.bridges.vision_seat import camera_gate

        hook = camera_gate(prep.world, sc.vision.start_distance_m, recorder)
    if sc.vision.enabled and live is None:
        from sitl.bridges.vision_seat import VisionSeat

        def factory(transport, clock):  # noqa: ANN001, ANN202 - the runner's companion factory
            seat = VisionSeat(prep, recorder, transport, clock, overlay_path=overlay_path)
            seat_box.append(seat)
            return seat

    seat = None
    try:
        record = execute(prep, frame_hooks=[hook], tlog_path=tlog_path, live=live, companion_factory=factory,
                         before_clock=recorder.warm_up if live is not None else None, stop_requested=stop_requested)
        seat = seat_box[0] if seat_box else None
        overlay = seat.close() if seat is not None else None
    except BaseException:
        recorder.abort()
        if seat_box:
            seat_box[0].abort()
        raise
    video = recorder.close()
    flown = Flown(record, None, recorder, seat, video, overlay)
    return judged(prep, flown) if judge else flown


def judged(prep: Prepared, flown: Flown, live: dict[str, Any] | None = None) -> Flown:
    """``flown`` with its one result built (and live mode's block, when given)."""
    sc = prep.scenario
    camera = None
    if flown.recorder is not None:
        camera = CameraInfo(frames=flown.recorder.count, width_px=sc.camera.width_px,
                            height_px=sc.camera.height_px, fps=sc.camera.fps,
                            gl_renderer=getattr(flown.recorder.renderer, "gl_renderer", None))
    vision = flown.seat.summary() if flown.seat is not None else None
    result = build_result(prep, flown.record, vision=vision, camera=camera, live=live)
    return replace(flown, result=result)
