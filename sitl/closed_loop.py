"""One closed-loop run as users and sweeps get it: the flight, and when the scenario enables them,
the camera (rendered frames and their ground truth) and the vision module in the companion's seat.
The CLI's ``run``, the sweeps and the closed-loop tests all go through ``fly``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sitl.runner import LiveOptions, Prepared, RunOutput, execute


@dataclass
class Flown:
    output: RunOutput
    recorder: object | None = None  # sitl.frames.FrameRecorder
    seat: object | None = None  # sitl.onboard_seat.VisionSeat
    video: Path | None = None


def fly(
    prep: Prepared,
    video_path: Path | None = None,
    tlog_path: Path | None = None,
    live: LiveOptions | None = None,
    keep_frames: bool = False,
    frame_listener=None,
) -> Flown:
    """``frame_listener(time_s, frame, truth, state)`` also gets every rendered frame (live mode
    streams them to the onboard process)."""
    sc = prep.scenario
    camera_on = sc.camera.enabled or sc.vision.enabled or video_path is not None or frame_listener is not None
    if not camera_on:
        return Flown(execute(prep, tlog_path=tlog_path, live=live))
    from sitl.cli_scenes import shared_renderer
    from sitl.frames import FrameRecorder

    recorder = FrameRecorder(prep.world, sc, shared_renderer(), video_path=video_path, keep_frames=keep_frames,
                             source=prep.source)
    seat_box: list = []
    factory = None
    hook = recorder
    if frame_listener is not None:
        recorder.add_listener(frame_listener)
    if sc.vision.enabled:
        from sitl.onboard_seat import camera_gate

        hook = camera_gate(prep.world, sc.vision.start_distance_m, recorder)
    if sc.vision.enabled and live is None:
        from sitl.onboard_seat import VisionSeat

        def factory(transport, clock):
            seat = VisionSeat(prep, recorder, transport, clock)
            seat_box.append(seat)
            return seat

    try:
        out = execute(prep, frame_hooks=[hook], tlog_path=tlog_path, live=live, companion_factory=factory,
                      before_clock=recorder.warm_up if live is not None else None)
    except BaseException:
        recorder.abort()
        raise
    video = recorder.close()
    seat = seat_box[0] if seat_box else None
    if seat is not None:
        out.result["vision"] = seat.summary()
        _judge_decision(out.result, sc.expect.decision)
    out.result["camera"] = {"frames": recorder.count, "width_px": sc.camera.width_px,
                            "height_px": sc.camera.height_px, "fps": sc.camera.fps}
    return Flown(out, recorder, seat, video)


def _judge_decision(result: dict, expected: str | None) -> None:
    """The ``expect.decision`` criterion, judged on what the vision module decided."""
    if expected is None:
        return
    decision = (result.get("vision") or {}).get("decision") or {}
    actual = decision.get("action", "none")
    result["criteria"].append({"name": "vision_decision", "passed": actual == expected, "expected": expected,
                               "actual": actual})
    result["passed"] = all(c["passed"] for c in result["criteria"])
