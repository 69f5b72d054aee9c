"""What the sensor and the video link do to the image: resolution, colour, compression.

* **Low resolution**: the scene is drawn ``factor`` times finer than the sensor and averaged down
  (``cv2.INTER_AREA``, each sensor pixel the mean of its factor × factor block), as a real
  sensor integrates light over its pixel; ids and depth take the block's centre sample.
  ``CameraIntrinsics.scaled`` gives the fine camera, so the ground truth stays exact in sensor pixels.
* **Greyscale**: luma (ITU-R BT.601 weights, as ``cv2.cvtColor``), copied into all three channels
  so every consumer of an RGB frame still works.
* **Compression**: ``"jpeg:Q"`` (OpenCV's libjpeg at quality Q) or ``"h264:KBPS"`` (libx264 through
  PyAV at KBPS kilobits per second: every frame is coded as the intra frame of a stream at that
  bitrate would be, ``I_FRAME_SHARE`` times a mean frame's bits at the camera's frame rate (a
  still has no previous frame to predict from, and the same arguments must give the same bytes;
  what inter-frame prediction does to motion is not modelled). Both encoders run single-threaded,
  which makes them deterministic.
"""

from __future__ import annotations

import fractions
import re

import cv2
import numpy as np

COMPRESSION_HELP = "none, jpeg:Q (Q in 1..100) or h264:KBPS (KBPS in 100..100000)"
I_FRAME_SHARE = 4.0  # an intra frame of a one-second GOP takes about this many mean frames' bits
_SPEC = re.compile(r"^(none|jpeg:(\d+)|h264:(\d+(?:\.\d+)?))$")


def parse_compression(spec: str) -> tuple[str, float]:
    """``"none"`` → ("none", 0); ``"jpeg:80"`` → ("jpeg", 80); ``"h264:800"`` → ("h264", 800).
    ValueError naming the expected forms otherwise."""
    m = _SPEC.match(spec.strip()) if isinstance(spec, str) else None
    if m is None:
        raise ValueError(f"compression must be {COMPRESSION_HELP}, got {spec!r}")
    if m.group(2) is not None:
        q = int(m.group(2))
        if not 1 <= q <= 100:
            raise ValueError(f"compression jpeg:Q needs Q in 1..100, got {q}")
        return "jpeg", float(q)
    if m.group(3) is not None:
        kbps = float(m.group(3))
        if not 100 <= kbps <= 100_000:
            raise ValueError(f"compression h264:KBPS needs KBPS in 100..100000, got {kbps:g}")
        return "h264", kbps
    return "none", 0.0


def area_downsample(rgb: np.ndarray, factor: int) -> np.ndarray:
    """(H·f, W·f, C) uint8 → (H, W, C): each output pixel the mean of its f × f block."""
    if factor == 1:
        return rgb
    h, w = rgb.shape[0] // factor, rgb.shape[1] // factor
    return cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)


def centre_samples(a: np.ndarray, factor: int) -> np.ndarray:
    """(H·f, W·f) → (H, W): the sample nearest each block's centre (ids, depth: never averaged)."""
    if factor == 1:
        return a
    c = factor // 2
    return np.ascontiguousarray(a[c::factor, c::factor])


def to_grey(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB → (H, W, 3) with the luma in every channel."""
    y = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    return np.repeat(y[..., None], 3, axis=2)


def compress(rgb: np.ndarray, spec: str, frame_rate_hz: float = 30.0) -> np.ndarray:
    """The frame after a round trip through the encoder ``spec`` (see :func:`parse_compression`)."""
    kind, value = parse_compression(spec)
    if kind == "none":
        return rgb
    if kind == "jpeg":
        ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, int(value)])
        if not ok:
            raise RuntimeError("scenes.sensor: OpenCV could not JPEG-encode the frame")
        return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
    return _h264_round_trip(rgb, value, frame_rate_hz)


def _h264_round_trip(rgb: np.ndarray, kbps: float, frame_rate_hz: float) -> np.ndarray:
    import av  # PyAV: only needed for this option

    h, w = rgb.shape[:2]
    # yuv420p needs even sizes: pad by replicating the last row/column, crop after decoding
    ph, pw = h + (h & 1), w + (w & 1)
    img = np.pad(rgb, ((0, ph - h), (0, pw - w), (0, 0)), mode="edge") if (ph, pw) != (h, w) else rgb
    enc = av.CodecContext.create("libx264", "w")
    enc.width, enc.height, enc.pix_fmt = pw, ph, "yuv420p"
    enc.time_base = fractions.Fraction(1, max(int(round(frame_rate_hz)), 1))
    rate = kbps * I_FRAME_SHARE  # kbit/s if every frame were an intra frame
    enc.bit_rate = int(rate * 1000)
    enc.thread_count = 1
    frame_kbit = max(rate / frame_rate_hz, 1.0)
    enc.options = {
        "preset": "veryfast",
        "tune": "zerolatency",
        "x264-params": f"keyint=1:vbv-maxrate={rate:.0f}:vbv-bufsize={frame_kbit:.0f}:threads=1:sliced-threads=0",
    }
    packets = list(enc.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")))
    packets += list(enc.encode(None))
    dec = av.CodecContext.create("h264", "r")
    dec.thread_count = 1
    frames = [f for p in packets for f in dec.decode(p)] + list(dec.decode(None))
    if not frames:
        raise RuntimeError("scenes.sensor: the H.264 round trip returned no frame")
    out = frames[0].to_ndarray(format="rgb24")
    return np.ascontiguousarray(out[:h, :w])
