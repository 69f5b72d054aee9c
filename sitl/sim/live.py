"""Live mode: the rig as separate processes on loopback, as on a real aircraft.

This process runs JSBSim, the autopilot stub and the renderer paced to the wall clock, serves
MAVLink on UDP and the camera as an H.264 RTP stream (UDP 5600, with an SDP file); a second process,
`runway-sitl onboard`, receives both, runs the vision pipeline and sends its decision over MAVLink.
The same scenario gives the same decision as in lockstep: only the transport and the clock differ.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sitl.sim.closed_loop import Flown, fly, judged
from sitl.sim.runner import LiveOptions
from sitl.world.setup import Prepared


@dataclass
class LiveRun:
    flown: Flown  # judged, with the live block in its result
    onboard: dict  # the onboard process's summary.json, or {"error": ...}
    onboard_log: str
    frames_sent: int
    send_latency_ms_median: float | None  # hand-over to the video server (queueing)
    # render -> pipeline result (ms) of every frame the onboard process ran the pipeline on, and
    # how many frames it received at all (the rest were lost on the way or dropped while it was busy)
    latency_ms: list[float] = field(default_factory=list)
    frames_received: int = 0
    encode_ms_median: float | None = None  # colour conversion + libx264 + RTP, in the encoder thread
    # frames streamed between the first and the last frame the onboard process received, and how
    # many of those it never got (lost on the way or dropped from its queue). The onboard module
    # leaves after touchdown, so the rollout's frames are streamed to nobody and do not count.
    frames_in_window: int = 0
    frames_lost: int = 0

    def latency_summary(self) -> dict[str, float | int | None]:
        v = np.asarray(self.latency_ms, float)
        return {"frames_streamed": self.frames_sent, "frames_received": self.frames_received,
                "frames_streamed_while_listening": self.frames_in_window, "frames_lost": self.frames_lost,
                "frames_processed": len(self.latency_ms),
                "render_to_result_ms_median": float(np.median(v)) if v.size else None,
                "render_to_result_ms_p99": float(np.percentile(v, 99)) if v.size else None,
                "render_to_result_ms_max": float(v.max()) if v.size else None}


def _intrinsics_file(prep: Prepared, path: Path) -> Path:
    from sitl.bridges.vision_seat import vision_intrinsics

    intr = vision_intrinsics(prep)
    path.write_text(json.dumps({"K": intr.K.tolist(), "dist": intr.dist.tolist(),
                                "width": intr.width, "height": intr.height}))
    return path


def onboard_argv(prep: Prepared, mavlink: str, sdp: Path, bank_dir: Path, intrinsics: Path, timeout_s: float,
                 out: Path) -> list[str]:
    """``runway-sitl onboard``'s arguments for ``prep``: every scenario value the lockstep seat
    uses (``sitl.bridges.vision_seat``), so the same scenario decides the same way in both modes."""
    from sitl.bridges.vision_seat import sf_model_file

    sc = prep.scenario
    cam = sc.camera
    d = sc.vision.decision
    argv = [
        "onboard",
        "--mavlink", mavlink, "--video", str(sdp), "--references", str(bank_dir),
        "--intrinsics", str(intrinsics), "--edges", sc.vision.edges, "--sf-trees", str(sc.vision.sf_trees),
        "--sf-blur", str(sc.vision.sf_blur_sigma), "--sf-noise-gate", str(sc.vision.sf_noise_gate),
        "--sf-snap", str(sc.vision.sf_snap_px),
        "--redetect-after-decision", str(sc.vision.redetect_after_decision_every),
        f"--camera-pitch={cam.pitch_deg}",
        "--decision-height", str(sc.approach.decision_height_m), "--window", str(d.window_frames),
        "--min-found-fraction", str(d.min_found_fraction), "--min-confidence", str(d.min_confidence),
        "--max-offset", str(d.max_lateral_offset_m), "--max-heading", str(d.max_heading_error_deg),
        "--redetect-every", str(sc.vision.redetect_every), "--edge-max-upscale", str(sc.vision.edge_max_upscale),
        "--runway-width", str(prep.world.runway.width_m),
        "--timeout", str(timeout_s), "--out", str(out), "--quiet",
    ] + (["--lights"] if sc.vision.lights else []) + (["--keyframes"] if sc.vision.keyframes else []) \
        + ([] if sc.vision.undistort_edges else ["--no-undistort"])
    model = sf_model_file(prep)
    if model is not None:
        argv += ["--sf-model", model]
    return argv


def run_live(
    prep: Prepared,
    scratch: Path,
    tlog_path: Path | None = None,
    mavlink_port: int = 14550,
    video_port: int = 5600,
    speedup: float = 1.0,
    onboard_timeout_s: float = 900.0,
    onboard_nice: int = 10,
    stop_requested=None,  # noqa: ANN001 - see sitl.sim.runner.execute
) -> LiveRun:
    """Fly ``prep`` in live mode with the onboard module as a child process.

    ``onboard_nice``: the onboard process runs at this niceness (POSIX), below the simulator. On one
    machine the two share the cores; the simulated world must keep to the wall clock, while the
    module under test may run late, and how late is what ``latency_summary`` measures. On a real
    rig it has a computer of its own. 0 gives both the same priority.
    """
    from sitl.bridges.references import bank_dir_for, build_reference_bank
    from sitl.bridges.video import VideoServer, video_stream_information

    sc = prep.scenario
    cam = sc.camera
    scratch.mkdir(parents=True, exist_ok=True)
    # The onboard computer gets the same reference bank a lockstep run uses (built once, cached).
    build_reference_bank(prep, count=sc.vision.references, detector=sc.vision.detector)
    bank_dir = bank_dir_for(prep, sc.vision.references, sc.vision.detector)
    intrinsics = _intrinsics_file(prep, scratch / "intrinsics.json")
    sdp = scratch / "camera.sdp"
    # Encoding in a worker thread overlaps it with the next frame's render (the recorder hands each
    # frame over and never writes into it again).
    server = VideoServer("rtp", "127.0.0.1", video_port, cam.width_px, cam.height_px, cam.fps, sdp_path=sdp,
                         background=True)
    cmd = [sys.executable, "-m", "sitl.cli", *onboard_argv(prep, f"udpout:127.0.0.1:{mavlink_port}", sdp, bank_dir,
                                                           intrinsics, onboard_timeout_s, scratch / "onboard")]
    # No preexec_fn (unsafe while threads run): the child's priority is lowered from here at once.
    onboard = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if onboard_nice and hasattr(os, "setpriority"):
        try:
            os.setpriority(os.PRIO_PROCESS, onboard.pid, os.getpriority(os.PRIO_PROCESS, 0) + onboard_nice)
        except OSError:
            pass  # it may already have ended; its exit is handled below
    latencies: list[float] = []
    sent = [0]
    rendered_at: dict[float, float] = {}  # stream time -> CLOCK_MONOTONIC when its render began

    def to_stream(time_s, frame, truth, state) -> None:
        t0 = time.perf_counter()
        # the recorder stamps the render's start; without the stamp, the hand-over time is used
        rendered_at[float(time_s)] = float(frame.meta.get("render_start_monotonic_s", time.monotonic()))
        server.send(frame.rgb, time_s)
        latencies.append((time.perf_counter() - t0) * 1000.0)
        sent[0] += 1

    info = video_stream_information("rtp", video_port, cam.width_px, cam.height_px, cam.fps, cam.hfov_deg)
    live = LiveOptions(port=mavlink_port, speedup=speedup, video_stream=info)
    try:
        flown = fly(prep, tlog_path=tlog_path, live=live, frame_listener=to_stream, stop_requested=stop_requested,
                    judge=False)
    finally:
        server.close()
        try:
            out, _ = onboard.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            onboard.kill()
            out, _ = onboard.communicate()
    summary_path = scratch / "onboard" / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {"error": "no summary written"}
    times = scratch / "onboard" / "frame_times.csv"
    lat, n_done = _render_to_result_ms(times, rendered_at)
    window, lost = _lost_frames(times, sorted(rendered_at))
    run = LiveRun(flown, summary, out or "", sent[0], float(np.median(latencies)) if latencies else None,
                  lat, n_done, float(np.median(server.encode_ms)) if server.encode_ms else None, window, lost)
    block = {"onboard": run.onboard, "frames_streamed": run.frames_sent,
             "handover_ms_median": run.send_latency_ms_median, "encode_ms_median": run.encode_ms_median,
             "latency": run.latency_summary(), "onboard_log_tail": run.onboard_log.splitlines()[-20:]}
    run.flown = judged(prep, flown, live=block)
    return run


def _lost_frames(path: Path, streamed: list[float]) -> tuple[int, int]:
    """(frames streamed from the first to the last one received, how many of them were not received)."""
    if not path.is_file():
        return 0, 0
    got = {float(line.split(",", 1)[0]) for line in path.read_text(encoding="utf-8").splitlines()[1:]}
    if not got:
        return 0, 0
    lo, hi = min(got), max(got)
    window = [t for t in streamed if lo <= t <= hi]
    return len(window), sum(t not in got for t in window)


def _render_to_result_ms(path: Path, rendered_at: dict[float, float]) -> tuple[list[float], int]:
    """Join the onboard process's per-frame wall times with the render times, on the stream time
    (carried in-band as a float64, so it matches exactly). CLOCK_MONOTONIC is one clock for every
    process on the machine, so the difference is the real render-to-result latency."""
    if not path.is_file():
        return [], 0
    out, n = [], 0
    for line in path.read_text(encoding="utf-8").splitlines()[1:]:
        t_stream, _, t_done, processed = (float(x) for x in line.split(","))
        n += 1
        if processed and t_stream in rendered_at:
            out.append((t_done - rendered_at[t_stream]) * 1000.0)
    return out, n
