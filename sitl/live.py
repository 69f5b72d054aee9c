"""Live mode: the rig as separate processes on loopback, as on a real aircraft.

This process runs JSBSim, the autopilot stub and the renderer paced to the wall clock, serves
MAVLink on UDP and the camera as an H.264 RTP stream (UDP 5600, with an SDP file); a second process,
`runway-sitl onboard`, receives both, runs the vision pipeline and sends its decision over MAVLink.
The same scenario gives the same decision as in lockstep: only the transport and the clock differ.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sitl.closed_loop import Flown, fly
from sitl.runner import LiveOptions, Prepared


@dataclass
class LiveRun:
    flown: Flown
    onboard: dict  # the onboard process's summary.json, or {"error": ...}
    onboard_log: str
    frames_sent: int
    send_latency_ms_median: float | None


def _intrinsics_file(prep: Prepared, path: Path) -> Path:
    from sitl.onboard_seat import vision_intrinsics

    intr = vision_intrinsics(prep)
    path.write_text(json.dumps({"K": intr.K.tolist(), "dist": intr.dist.tolist(),
                                "width": intr.width, "height": intr.height}))
    return path


def run_live(
    prep: Prepared,
    scratch: Path,
    tlog_path: Path | None = None,
    mavlink_port: int = 14550,
    video_port: int = 5600,
    speedup: float = 1.0,
    onboard_timeout_s: float = 900.0,
) -> LiveRun:
    """Fly ``prep`` in live mode with the onboard module as a child process."""
    from sitl.cli_references import bank_cache_key, build_reference_bank
    from sitl.onboard_seat import CACHE_DIR
    from sitl.video import VideoServer, video_stream_information

    sc = prep.scenario
    cam = sc.camera
    scratch.mkdir(parents=True, exist_ok=True)
    # The onboard computer gets the same reference bank a lockstep run uses (built once, cached).
    build_reference_bank(prep, count=sc.vision.references, detector=sc.vision.detector, cache_dir=CACHE_DIR)
    bank_dir = CACHE_DIR / bank_cache_key(prep.world, sc, sc.vision.references, sc.vision.detector)
    intrinsics = _intrinsics_file(prep, scratch / "intrinsics.json")
    sdp = scratch / "camera.sdp"
    server = VideoServer("rtp", "127.0.0.1", video_port, cam.width_px, cam.height_px, cam.fps, sdp_path=sdp)
    d = sc.vision.decision
    cmd = [
        str(Path(sys.executable).with_name("runway-sitl")), "onboard",
        "--mavlink", f"udpout:127.0.0.1:{mavlink_port}", "--video", str(sdp), "--references", str(bank_dir),
        "--intrinsics", str(intrinsics), "--edges", sc.vision.edges, "--mount-pitch", str(-cam.pitch_deg),
        "--decision-height", str(sc.approach.decision_height_m), "--window", str(d.window_frames),
        "--timeout", str(onboard_timeout_s), "--out", str(scratch / "onboard"), "--quiet",
    ]
    onboard = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    latencies: list[float] = []
    sent = [0]

    def to_stream(time_s, frame, truth, state) -> None:
        t0 = time.perf_counter()
        server.send(frame.rgb, time_s)
        latencies.append((time.perf_counter() - t0) * 1000.0)
        sent[0] += 1

    info = video_stream_information("rtp", video_port, cam.width_px, cam.height_px, cam.fps, cam.hfov_deg)
    live = LiveOptions(port=mavlink_port, speedup=speedup, video_stream=info)
    try:
        flown = fly(prep, tlog_path=tlog_path, live=live, frame_listener=to_stream)
    finally:
        server.close()
        try:
            out, _ = onboard.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            onboard.kill()
            out, _ = onboard.communicate()
    summary_path = scratch / "onboard" / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {"error": "no summary written"}
    return LiveRun(flown, summary, out or "", sent[0], float(np.median(latencies)) if latencies else None)
