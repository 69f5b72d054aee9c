"""Video out of the simulator: H.264 encode rate, and render->decode latency of the live RTP stream.

Run with ``.venv/bin/python -m bench video`` (about 20 s). Frames are a real photograph
(scikit-image's ``astronaut``, upscaled) panned by a few pixels per frame, so the encoder sees
texture and motion rather than a flat synthetic card.

- Encode rate: RGB ndarray -> yuv420p -> libx264 packets with the live options (ultrafast,
  zerolatency, keyframe each second), on both cores as in live mode.
- MP4 rate: :class:`sitl.bridges.video.Mp4Writer` (veryfast, deterministic options) at 640x480.
- Latency: :class:`sitl.bridges.video.VideoServer` sends RTP to loopback at 1280x720, 30 frames/s, for
  10 s; the receiver runs in its own process (``python -m vision.stream``), as the companion computer
  would. Latency is from the call to ``send()`` to the decoded RGB frame in the receiver's hands,
  matched by the simulated time stamped in each frame; both processes read CLOCK_MONOTONIC.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np
import skimage.data

from bench.common import Figure
from sitl.bridges.video import TIME_BASE, Mp4Writer, VideoServer, _Yuv420, live_encoder_options

FPS = 30
LATENCY_SECONDS = 10.0
PORT = 5640  # RTP on 5640, RTCP on 5641: clear of the 5600/5601 a live run may be using


class _Pan:
    """Frames of a width x height window panning across an upscaled photograph."""

    def __init__(self, width: int, height: int) -> None:
        photo = skimage.data.astronaut()
        self.big = cv2.resize(photo, (width + 400, height + 200), interpolation=cv2.INTER_CUBIC)
        self.width, self.height = width, height

    def __call__(self, i: int) -> np.ndarray:
        x, y = (3 * i) % 400, (i // 2) % 200
        return np.ascontiguousarray(self.big[y : y + self.height, x : x + self.width])


def _encode_rate(width: int, height: int, n: int) -> float:
    """Frames per second through RGB->YUV and libx264 with the live options."""
    pan = _Pan(width, height)
    frames = [pan(i) for i in range(n)]
    cc = av.CodecContext.create("libx264", "w")
    cc.width, cc.height, cc.pix_fmt = width, height, "yuv420p"
    cc.time_base, cc.framerate = TIME_BASE, Fraction(FPS)
    cc.options = live_encoder_options(FPS)  # set once, before the codec opens
    yuv = _Yuv420()
    for i in range(10):  # warm-up: codec open, first keyframe
        cc.encode(yuv(frames[i], i * 3000))
    t0 = time.perf_counter()
    for i, f in enumerate(frames):
        cc.encode(yuv(f, (i + 10) * 3000))
    elapsed = time.perf_counter() - t0
    cc.encode(None)
    return n / elapsed


def _mp4_rate(width: int, height: int, n: int) -> float:
    pan = _Pan(width, height)
    frames = [pan(i) for i in range(n)]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with Mp4Writer(Path(tmp) / "bench.mp4", width, height, FPS) as w:
            for i, f in enumerate(frames):
                w.write(f, i / FPS)
        return n / (time.perf_counter() - t0)


def _rtp_latency(width: int, height: int, seconds: float) -> dict[str, float]:
    """Send RTP for ``seconds`` in real time; a receiver process logs each frame's arrival."""
    pan = _Pan(width, height)
    n = int(seconds * FPS)
    with tempfile.TemporaryDirectory() as tmp:
        sdp = Path(tmp) / "camera.sdp"
        with VideoServer("rtp", port=PORT, width=width, height=height, fps=FPS, sdp_path=sdp) as server:
            rx = subprocess.Popen(
                [sys.executable, "-m", "vision.stream", str(sdp), "--seconds", str(seconds + 2.0), "--frames-log"],
                stdout=subprocess.PIPE,
                text=True,
            )
            time.sleep(1.0)  # let the receiver start and bind (Python + PyAV import)
            sent: dict[float, float] = {}
            t0 = time.perf_counter()
            for i in range(n):
                while time.perf_counter() - t0 < i / FPS:
                    time.sleep(0.0005)
                frame, t_sim = pan(i), i / FPS
                sent[t_sim] = time.monotonic()
                server.send(frame, t_sim)
            out, _ = rx.communicate(timeout=seconds + 20.0)
    report = json.loads(out)
    lat_ms = sorted((t_rx - sent[pts]) * 1e3 for pts, t_rx in report["frames"] if pts in sent)
    if not lat_ms:
        raise RuntimeError(f"the receiver decoded nothing: {report}")
    first_pts = report["frames"][0][0]
    expected = sum(1 for t in sent if t >= first_pts)
    return {
        "median_ms": statistics.median(lat_ms),
        "p99_ms": lat_ms[min(len(lat_ms) - 1, int(round(0.99 * (len(lat_ms) - 1))))],
        "max_ms": lat_ms[-1],
        "frames": float(len(lat_ms)),
        "missing": float(expected - len(lat_ms)),
        "kbit_s": server.bytes_sent * 8 / 1e3 / seconds,
    }


def run() -> list[Figure]:
    figures = [
        Figure(
            "encode 640x480 (ultrafast, zerolatency)",
            _encode_rate(640, 480, 300),
            "frames/s",
            goal=">= 30",
            note="RGB->yuv420p + libx264, 2 cores",
        ),
        Figure(
            "encode 1280x720 (ultrafast, zerolatency)",
            _encode_rate(1280, 720, 150),
            "frames/s",
            goal=">= 30",
            note="RGB->yuv420p + libx264, 2 cores",
        ),
        Figure(
            "Mp4Writer 640x480 (veryfast, crf 20)", _mp4_rate(640, 480, 120), "frames/s", note="deterministic options"
        ),
    ]
    lat = _rtp_latency(1280, 720, LATENCY_SECONDS)
    note = (
        f"{lat['frames']:.0f} frames decoded, {lat['missing']:.0f} missing after the first; "
        f"{lat['kbit_s']:.0f} kbit/s"
    )
    figures += [
        Figure("RTP loopback latency 1280x720@30, median", lat["median_ms"], "ms", goal="< 100", note=note),
        Figure("RTP loopback latency 1280x720@30, 99th percentile", lat["p99_ms"], "ms", goal="< 100", note=note),
        Figure("RTP loopback latency 1280x720@30, max", lat["max_ms"], "ms", note=note),
        Figure("RTP loopback frames missing after join", lat["missing"], "frames", goal="0", note=note),
    ]
    return figures
