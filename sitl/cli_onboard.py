"""``runway-sitl onboard``: the vision computer as its own process, against a live autopilot.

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

import argparse
import math
import time
from pathlib import Path

from sitl.cli_references import run_main
from sitl.cli_vision import detection_row, load_intrinsics, sf_model_path, write_tables
from sitl.errors import InputError
from vision.decision import DecisionConfig
from vision.edges import EdgeConfig
from vision.onboard import OnboardComputer, UdpTransport, parse_mavlink_url
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.references import BankError, ReferenceBank

__all__ = ["add_subcommands", "cmd_onboard", "main"]


def _size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise InputError("--size", text, "expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if w < 8 or h < 8:
        raise InputError("--size", text, "must be at least 8x8")
    return w, h


def _receiver(source: str, timeout_s: float, max_queue: int):
    try:
        from vision.stream import StreamOpenError, VideoReceiver
    except ImportError as exc:
        raise InputError("--video", source, f"the video receiver (vision/stream.py) is not available: {exc}") from None
    try:
        return VideoReceiver(source, timeout_s=0.05, open_timeout_s=timeout_s, max_queue=max_queue)
    except (StreamOpenError, ValueError) as exc:
        raise InputError("--video", "", str(exc)) from None


def cmd_onboard(args: argparse.Namespace) -> int:
    # Everything checked before connecting.
    try:
        parse_mavlink_url(args.mavlink)
    except ValueError as exc:
        raise InputError("--mavlink", args.mavlink, str(exc)) from None
    if args.open_timeout is None:
        args.open_timeout = args.timeout  # a camera that starts late (gated by distance) is not an error
    for name in ("decision_height", "timeout", "video_timeout", "open_timeout"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')}", str(v), "must be > 0")
    if args.redetect_after_decision < 1:
        raise InputError("--redetect-after-decision", str(args.redetect_after_decision), "must be >= 1 (frames)")
    if args.video_queue < 1:
        raise InputError("--video-queue", str(args.video_queue), "must be >= 1 (frames)")
    try:
        bank = ReferenceBank.load(args.references)
    except BankError as exc:
        raise InputError("--references", args.references, str(exc)) from None
    if args.intrinsics is not None and args.size is None:
        size = _size_from_file(args.intrinsics)
    else:
        size = _size(args.size or "1280x720")
    intr = load_intrinsics(args.intrinsics, size[0], size[1], args.hfov)
    if (intr.height, intr.width) not in {r.shape for r in bank.references} and not args.any_bank_size:
        raise InputError("--references", args.references, f"the bank's references are not {intr.width}x{intr.height} "
                         "like the camera (rebuild it, or pass --any-bank-size)")
    key = None
    if args.signing_key:
        from sitl.cli import read_signing_key

        key = read_signing_key(args.signing_key)
    sf_model = sf_model_path(args.sf_model) if args.edges == "sf" else None
    try:
        edges = EdgeConfig(method=args.edges, model_path=sf_model, sf_trees=args.sf_trees)
        pipe = VisionPipeline(PipelineConfig(edges=edges, mount_pitch_deg=args.mount_pitch), bank, intr)
        decision = DecisionConfig(decision_height_m=args.decision_height, window_frames=args.window)
    except ValueError as exc:
        raise InputError("config", "", str(exc)) from None
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "exists and is not a folder")
    rx = _receiver(args.video, args.open_timeout, args.video_queue)
    try:
        return _run(args, rx, pipe, decision, intr, key, out)
    finally:
        rx.close()


def _size_from_file(path: str) -> tuple[int, int]:
    import yaml

    p = Path(path)
    if not p.is_file():
        raise InputError(path, "", "intrinsics file not found")
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        doc = None
    w = doc.get("width", doc.get("width_px")) if isinstance(doc, dict) else None
    h = doc.get("height", doc.get("height_px")) if isinstance(doc, dict) else None
    if not (isinstance(w, int) and isinstance(h, int)):
        raise InputError(path, "width/height", "not in the file: give the image size with --size WxH")
    return w, h


def _run(args: argparse.Namespace, rx, pipe: VisionPipeline, decision: DecisionConfig, intr, key: bytes | None,
         out: Path | None) -> int:
    from vision.stream import StreamEnded, StreamError

    t0 = time.monotonic()

    def clock() -> float:
        return time.monotonic() - t0

    transport = UdpTransport(args.mavlink)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    onboard = OnboardComputer(transport, pipe, decision, system_id=args.system_id, clock=clock,
                              target_system=args.target_system, video_timeout_s=args.video_timeout,
                              redetect_after_decision_every=args.redetect_after_decision,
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
            out.mkdir(parents=True, exist_ok=True)
            rows = [detection_row(d, d.frame_index, None) for d in onboard.detections]
            write_tables(out, rows, onboard.summary())
            _write_frame_times(out / "frame_times.csv", frame_times)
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
    tmp = path.with_name(f".{path.name}.tmp")
    lines = ["stream_time_s,received_monotonic_s,done_monotonic_s,processed"] + [
        f"{a!r},{b:.6f},{c:.6f},{int(d)}" for a, b, c, d in rows]
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tmp.replace(path)


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register ``onboard``."""
    o = sub.add_parser(
        "onboard", help="run the vision computer against a live autopilot (MAVLink UDP + video stream)",
        description="The onboard vision computer as its own process: MAVLink to the autopilot, the camera "
        "stream in, land/abort at the decision height. Exit 0 when the decision was acknowledged, 1 on "
        "timeout or refusal, 2 on bad input.",
    )
    o.add_argument("--mavlink", default="udpout:127.0.0.1:14550", help="udpout:HOST:PORT or udpin:HOST:PORT")
    o.add_argument("--video", required=True, metavar="SDP_OR_URL", help="SDP file, udp:// URL or video file")
    o.add_argument("--references", required=True, metavar="DIR", help="reference bank folder")
    o.add_argument("--intrinsics", metavar="FILE", help="JSON/YAML with K, dist (and width/height)")
    o.add_argument("--hfov", type=float, default=None, metavar="DEG", help="horizontal field of view (default 60)")
    o.add_argument("--size", default=None, metavar="WxH", help="image size (default 1280x720)")
    o.add_argument("--edges", choices=["canny", "sf"], default="canny")
    o.add_argument("--sf-trees", type=int, default=2, dest="sf_trees", metavar="N",
                   help="Structured Forests trees evaluated per location (default 2)")
    o.add_argument("--sf-model", metavar="FILE")
    o.add_argument("--mount-pitch", type=float, default=8.0, metavar="DEG",
                   help="camera tilt below the body x axis, + down (default 8: the scenario's camera.pitch_deg -8)")
    o.add_argument("--decision-height", type=float, default=30.0, metavar="M")
    o.add_argument("--window", type=int, default=15, metavar="N", help="frames the decision looks back over")
    o.add_argument("--signing-key", metavar="FILE", help="sign with this key (32-byte file or passphrase file)")
    o.add_argument("--system-id", type=int, default=1)
    o.add_argument("--target-system", type=int, default=1)
    o.add_argument("--timeout", type=float, default=600.0, metavar="S", help="give up after S seconds")
    o.add_argument("--redetect-after-decision", type=int, default=10, dest="redetect_after_decision", metavar="N",
                   help="after the decision, look for a lost runway on every N-th frame only (default 10; 1: every "
                        "frame)")
    o.add_argument("--video-queue", type=int, default=8, dest="video_queue", metavar="N",
                   help="decoded frames held while the pipeline is busy (a re-detection takes longer than a "
                        "frame period); beyond N the oldest are dropped (default 8: 0.27 s at 30 fps)")
    o.add_argument("--video-timeout", type=float, default=1.0, metavar="S", help="no frame this long: video lost")
    o.add_argument("--open-timeout", type=float, default=None, metavar="S",
                   help="wait this long for the stream to start (default: --timeout), then go on without video")
    o.add_argument("--exit-on-decision", action="store_true",
                   help="leave as soon as the decision is acknowledged (default: stay until touchdown or go-around)")
    o.add_argument("--any-bank-size", action="store_true")
    o.add_argument("--out", metavar="DIR", help="also write detections.parquet/.csv and summary.json here")
    o.add_argument("--quiet", action="store_true")
    o.set_defaults(func=cmd_onboard)


def main(argv: list[str] | None = None) -> int:
    """``onboard`` on its own (``python -m sitl.cli_onboard``)."""
    return run_main(add_subcommands, argv)


if __name__ == "__main__":
    raise SystemExit(main())
