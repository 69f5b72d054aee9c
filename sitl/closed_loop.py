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
) -> Flown:
    sc = prep.scenario
    camera_on = sc.camera.enabled or sc.vision.enabled or video_path is not None
    if not camera_on:
        return Flown(execute(prep, tlog_path=tlog_path, live=live))
    from sitl.cli_scenes import shared_renderer
    from sitl.frames import FrameRecorder

    recorder = FrameRecorder(prep.world, sc, shared_renderer(), video_path=video_path, keep_frames=keep_frames)
    seat_box: list = []
    factory = None
    hook = recorder
    if sc.vision.enabled:
        from sitl.onboard_seat import VisionSeat, camera_gate

        hook = camera_gate(prep.world, sc.vision.start_distance_m, recorder)

        def factory(transport, clock):
            seat = VisionSeat(prep, recorder, transport, clock)
            seat_box.append(seat)
            return seat

    try:
        out = execute(prep, frame_hooks=[hook], tlog_path=tlog_path, live=live, companion_factory=factory)
    except BaseException:
        recorder.abort()
        raise
    video = recorder.close()
    seat = seat_box[0] if seat_box else None
    if seat is not None:
        out.result["vision"] = seat.summary()
    out.result["camera"] = {"frames": recorder.count, "width_px": sc.camera.width_px,
                            "height_px": sc.camera.height_px, "fps": sc.camera.fps}
    return Flown(out, recorder, seat, video)
