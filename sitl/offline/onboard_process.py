"""The onboard vision computer as its own process, against a live autopilot (``runway-sitl onboard``).

It connects to the autopilot over MAVLink UDP (``--mavlink udpout:127.0.0.1:14550``: the stub's
``runway-sitl autopilot`` or a real flight controller's telemetry port), reads the camera stream
(``--video``: an SDP file for RTP, a ``udp://`` MPEG-TS URL, or a video file; see
``vision/stream.py``), runs the vision pipeline on every frame during the landing phase, and at the
decision height sends the decision (DO_GO_AROUND or NAV_LAND) until the autopilot acknowledges it.
It stops once the decision is acknowledged and the vehicle has left the landing phase (touchdown
or go-around; it keeps its heartbeat going until then, since the autopilot treats a silent
companion on final as a lost link; a vehicle silent for 3 s ends the wait too): exit 0. At
``--timeout``, or when the command is refused or never answered: exit 1. Bad input is reported
before anything connects: exit 2.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

from sitl.config.values import parse_size
from sitl.errors import InputError
from sitl.offline.detections import detection_row, detections_table
from sitl.offline.inputs import load_intrinsics, sf_model_path, size_from_intrinsics
from sitl.output.run_folder import RunFolder
from vision.decision import DecisionConfig
from vision.edges import EdgeConfig
from vision.layout import RunwayLayout
from vision.onboard import OnboardComputer, UdpTransport, parse_mavlink_url
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.references import BankError, ReferenceBank
from vision.tracker import TrackerConfig

__all__ = ["OnboardOptions", "run_onboard"]


@dataclass(frozen=True)
class OnboardOptions:
    """What ``runway-sitl onboard`` takes (the CLI's flags, one field each). ``signing_key`` is
    the key itself (32 bytes), read by the caller."""

    video: str
    references: str
    mavlink: str = "udpout:127.0.0.1:14550"
    intrinsics: str | None = None
    hfov: float | None = None
    size: str | None = None
    edges: str = "canny"
    sf_trees: int = 2
    sf_blur: float = 0.0
    sf_noise_gate: float = 2.0
    sf_snap: int = 3
    sf_model: str | None = None
    lights: bool = False  # fall back on the runway's light pattern when matching fails (vision.lights)
    keyframes: bool = False  # match the last re-detection's frame when the bank fails (vision.keyframes)
    undistort_edges: bool = True  # a distorted lens: lines fitted in the undistorted image (vision.undistort_edges)
    camera_pitch: float = -8.0  # as the scenario's camera.pitch_deg: negative looks down
    decision_height: float = 30.0
    window: int = 15
    # the rest of the decision's criteria and the pipeline's settings a scenario sets (live mode
    # passes them all, so the same scenario decides the same way in both modes); defaults: the configs'
    min_found_fraction: float | None = None
    min_confidence: float | None = None
    max_offset: float | None = None
    max_heading: float | None = None
    redetect_every: int | None = None
    edge_max_upscale: float | None = None
    runway_width: float | None = None
    signing_key: bytes | None = None
    system_id: int = 1
    target_system: int = 1
    timeout: float = 600.0
    redetect_after_decision: int = 10
    video_queue: int = 8
    video_timeout: float = 1.0
    open_timeout: float | None = None
    exit_on_decision: bool = False
    any_bank_size: bool = False
    out: str | None = None
    quiet: bool = False



def _receiver(source: str, timeout_s: float, max_queue: int):
    try:
        from vision.stream import StreamOpenError, VideoReceiver
    except ImportError as exc:
        raise InputError("--video", source, f"the video receiver (vision/stream.py) is not available: {exc}") from None
    try:
        return VideoReceiver(source, timeout_s=0.05, open_timeout_s=timeout_s, max_queue=max_queue)
    except (StreamOpenError, ValueError) as exc:
        raise InputError("--video", "", str(exc)) from None


def run_onboard(args: OnboardOptions) -> int:
    """Check everything, connect, run until the decision is acknowledged and the vehicle has left
    the landing phase. 0: acknowledged; 1: no decision, refused or unanswered."""
    try:
        parse_mavlink_url(args.mavlink)
    except ValueError as exc:
        raise InputError("--mavlink", args.mavlink, str(exc)) from None
    if args.open_timeout is None:
        args = replace(args, open_timeout=args.timeout)  # a camera that starts late (gated by distance) is fine
    for name in ("decision_height", "timeout", "video_timeout", "open_timeout"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')}", str(v), "must be > 0")
    if args.redetect_after_decision < 1:
        raise InputError("--redetect-after-decision", str(args.redetect_after_decision), "must be >= 1 (frames)")
    if args.video_queue < 1:
        raise InputError("--video-queue", str(args.video_queue), "must be >= 1 (frames)")
    if args.redetect_every is not None and args.redetect_every < 1:
        raise InputError("--redetect-every", str(args.redetect_every), "must be >= 1 (frames)")
    # the ranges of the scenario keys these flags carry, read from the scenario's schema so that
    # whatever a scenario may set, live mode can pass (the runway width comes from the runway data)
    from sitl.config.scenario import Vision, VisionDecision

    dec = VisionDecision
    for flag, v, (lo, hi) in (("--min-found-fraction", args.min_found_fraction, _bounds(dec, "min_found_fraction")),
                              ("--min-confidence", args.min_confidence, _bounds(dec, "min_confidence")),
                              ("--max-offset", args.max_offset, _bounds(dec, "max_lateral_offset_m")),
                              ("--max-heading", args.max_heading, _bounds(dec, "max_heading_error_deg")),
                              ("--edge-max-upscale", args.edge_max_upscale, _bounds(Vision, "edge_max_upscale")),
                              ("--sf-noise-gate", args.sf_noise_gate, _bounds(Vision, "sf_noise_gate")),
                              ("--sf-snap", args.sf_snap, _bounds(Vision, "sf_snap_px")),
                              ("--runway-width", args.runway_width, (1.0, 1000.0))):
        if v is not None and not (math.isfinite(v) and lo <= v <= hi):
            raise InputError(flag, str(v), f"must be in [{lo:g}, {hi:g}]")
    try:
        bank = ReferenceBank.load(args.references)
    except BankError as exc:
        raise InputError("--references", args.references, str(exc)) from None
    if args.intrinsics is not None and args.size is None:
        size = size_from_intrinsics(args.intrinsics)
    else:
        size = parse_size(args.size or "1280x720")
    intr = load_intrinsics(args.intrinsics, size[0], size[1], args.hfov)
    if (intr.height, intr.width) not in {r.shape for r in bank.references} and not args.any_bank_size:
        raise InputError("--references", args.references, f"the bank's references are not {intr.width}x{intr.height} "
                         "like the camera (rebuild it, or pass --any-bank-size)")
    key = args.signing_key
    try:
        cfg, decision, layout = onboard_configs(args, bank)
        pipe = VisionPipeline(cfg, bank, intr)
    except ValueError as exc:
        raise InputError("config", "", str(exc)) from None
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "exists and is not a folder")
    rx = _receiver(args.video, args.open_timeout, args.video_queue)
    try:
        return _run(args, rx, pipe, decision, intr, key, out, layout)
    finally:
        rx.close()



def _bounds(model: type, field: str) -> tuple[float, float]:
    """The ``ge`` / ``le`` bounds of a scenario model's field."""
    meta = model.model_fields[field].metadata
    return (next(float(m.ge) for m in meta if hasattr(m, "ge")), next(float(m.le) for m in meta if hasattr(m, "le")))


def onboard_configs(args: OnboardOptions, bank: ReferenceBank) -> tuple[PipelineConfig, DecisionConfig, RunwayLayout]:
    """The pipeline's and the decision's configuration, and the runway layout of the bank's meta
    (for the wrong-runway check), from the options: what the lockstep seat builds from a scenario
    (``sitl.bridges.vision_seat.pipeline_config`` / ``decision_config``) when live mode passes that
    scenario's values. InputError for a malformed layout; ValueError for a bad value."""
    from vision.roi import RoiConfig

    sf_model = sf_model_path(args.sf_model) if args.edges == "sf" else None
    try:
        layout = RunwayLayout.from_meta(bank.meta, f"{args.references}: manifest.json meta")
    except ValueError as exc:
        raise InputError("--references", args.references, str(exc)) from None
    given = {k: v for k, v in (("min_found_fraction", args.min_found_fraction), ("min_confidence", args.min_confidence),
                               ("max_lateral_offset_m", args.max_offset), ("max_heading_error_deg", args.max_heading))
             if v is not None}
    edges = EdgeConfig(method=args.edges, model_path=sf_model, sf_trees=args.sf_trees, sf_blur_sigma=args.sf_blur,
                       sf_noise_gate=args.sf_noise_gate, sf_snap_px=args.sf_snap,
                       **({} if args.edge_max_upscale is None else {"max_upscale": args.edge_max_upscale}))
    tracker = TrackerConfig() if args.redetect_every is None else TrackerConfig(redetect_every=args.redetect_every)
    cfg = PipelineConfig(edges=edges, tracker=tracker, mount_pitch_deg=-args.camera_pitch,
                         roi=RoiConfig(lights=args.lights, keyframe=args.keyframes), runway_width_m=args.runway_width,
                         undistort_edges=args.undistort_edges)
    decision = DecisionConfig(decision_height_m=args.decision_height, window_frames=args.window, **given)
    return cfg, decision, layout


def _run(args: OnboardOptions, rx, pipe: VisionPipeline, decision: DecisionConfig, intr, key: bytes | None,
         out: Path | None, layout: RunwayLayout | None = None) -> int:
    from vision.stream import StreamEnded, StreamError

    t0 = time.monotonic()

    def clock() -> float:
        return time.monotonic() - t0

    transport = UdpTransport(args.mavlink)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    onboard = OnboardComputer(transport, pipe, decision, system_id=args.system_id, clock=clock,
                              target_system=args.target_system, video_timeout_s=args.video_timeout,
                              redetect_after_decision_every=args.redetect_after_decision, layout=layout,
                              on_statustext=lambda sev, text: say(f"vehicle: {text.rstrip(chr(0))}"))
    if key is not None:
        onboard.setup_signing(key)
    say(f"onboard: MAVLink {args.mavlink}, video {args.video}, {len(pipe.detector.bank)} references, "  # type: ignore[union-attr]
        f"decision at {decision.decision_height_m:g} m")
    stream_ok, size_checked, done_at = True, False, None
    # Per processed frame: its stream time and the wall clock (CLOCK_MONOTONIC, shared by every
    # process on the machine) when it arrived and when the pipeline was done with it, so the rig can
    # measure render-to-result latency across the process boundary.
    frame_times: list[tuple[float, float, float, bool]] = []
    try:
        while clock() < args.timeout:
            if stream_ok:
                try:
                    item = rx.read(timeout_s=0.02)
                except StreamEnded:
                    stream_ok, item = False, None
                    say("onboard: video ended")
                except StreamError as exc:
                    if not size_checked and "no decodable video within" not in str(exc):
                        raise InputError("--video", "", str(exc)) from None  # a source that cannot work
                    # no stream in time, or it died: carry on without video (lost video aborts at DH)
                    stream_ok, item = False, None
                    say(f"onboard: video: {exc}")
                if item is not None:
                    frame = item.frame_rgb
                    if not size_checked:
                        if frame.shape[:2] != (intr.height, intr.width):
                            raise InputError("--video", args.video, f"frames are {frame.shape[1]}x{frame.shape[0]} "
                                             f"but the intrinsics are for {intr.width}x{intr.height}")
                        size_checked = True
                    t_in = time.monotonic()
                    det = onboard.on_frame(frame[..., ::-1], clock())
                    frame_times.append((float(item.pts_s), t_in, time.monotonic(), det is not None))
            else:
                time.sleep(0.02)
            onboard.update(clock())
            if onboard.done and done_at is None:
                done_at = clock()
            # After an accepted decision keep the heartbeat going while the vehicle is still landing
            # (it treats a silent companion on final as a lost link), unless told to leave at once.
            silent = onboard.last_vehicle_s is not None and clock() - onboard.last_vehicle_s > 3.0
            if done_at is not None and clock() - done_at > 0.3 and (
                    args.exit_on_decision or not onboard.acknowledged or not onboard.landing or silent):
                break
    finally:
        transport.close()
        if out is not None:
            with RunFolder(out) as folder:
                rows = [detection_row(d, d.frame_index, None) for d in onboard.detections]
                folder.write_table("detections.parquet", detections_table(rows), csv_name="detections.csv")
                _write_frame_times(folder.path("frame_times.csv"), frame_times)
                folder.publish(onboard.summary(), "summary.json")
    s = onboard.summary()
    d, c = onboard.decision, onboard.command
    if d is None:
        say(f"onboard: no decision within {args.timeout:g} s ({'landing' if onboard.landing else 'not landing'}, "
            f"{len(onboard.detections)} frames processed, vehicle {'seen' if onboard.vehicle_seen else 'never heard'})")
        return 1
    assert c is not None
    fate = f"{c.result_name} after {len(c.sent_at_s)} send(s)" if c.result is not None else \
        f"not acknowledged after {len(c.sent_at_s)} send(s)"
    say(f"onboard: {d.action.value.upper()} at {d.height_m:.1f} m ({'; '.join(d.reasons)}); {c.name} {fate}; "
        f"{s['found']}/{s['detections']} frames with the runway")
    return 0 if c.accepted else 1


def _write_frame_times(path: Path, rows: list[tuple[float, float, float, bool]]) -> None:
    """One row per received frame; ``processed`` is 0 for frames before the landing phase."""
    lines = ["stream_time_s,received_monotonic_s,done_monotonic_s,processed"] + [
        f"{a!r},{b:.6f},{c:.6f},{int(d)}" for a, b, c, d in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
