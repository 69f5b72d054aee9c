"""Sensor and windscreen degradations of rendered crops, to score (and train) edge detectors on them.

Each class turns a clean ``(h, w, 3)`` uint8 RGB image into what a real camera of that kind might
deliver, seeded (same image, class and generator state -> same bytes), keeping the size, so the
segmentation and ground-truth boundaries of the clean crop still hold:

- ``noise``: Gaussian read noise plus Poisson-like shot noise (grey levels grow with the signal);
- ``motion_blur``: a line kernel 5-15 px long at a random angle; ``defocus``: a disc kernel;
- ``jpeg``: JPEG at quality 10-35; ``h264``: one frame through libx264 (PyAV) at a high CRF, with
  yuv420p chroma subsampling, as a video link delivers it;
- ``grey``: a monochrome sensor (the grey value in all three channels);
- ``vignetting``: radial fall-off to 35-60 % in the corners;
- ``low_res``: down to a quarter to a half of the size (area) and back up (linear);
- ``haze``: a veil of grey-blue airlight with a transmission of 0.35-0.6;
- ``glare``: a bright sun bloom at a random place with a veiling glow;
- ``lens_dirt``: blurred dark and bright specks (dust, drops) on the lens;
- ``streaks``: thin bright near-vertical rain streaks on the windscreen, blurred.

Edges that a detector finds in the degradation itself (noise, dirt, streaks) are false positives,
as on a real sensor.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

__all__ = ["AUGMENTATIONS", "augment"]


def _noise(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    x = img.astype(np.float32)
    read = float(rng.uniform(4.0, 9.0))
    shot = np.sqrt(np.maximum(x, 0.0) * float(rng.uniform(0.2, 0.6)))
    x = x + rng.normal(0.0, 1.0, x.shape).astype(np.float32) * (read + shot)
    return np.clip(x, 0, 255).round().astype(np.uint8)


def _motion_blur(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = int(rng.integers(5, 16))
    k = np.zeros((n, n), np.float32)
    k[n // 2, :] = 1.0
    rot = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(rng.uniform(0, 180)), 1.0)
    k = cv2.warpAffine(k, rot, (n, n))
    return cv2.filter2D(img, -1, k / max(float(k.sum()), 1e-6), borderType=cv2.BORDER_REFLECT)


def _defocus(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    r = float(rng.uniform(2.0, 4.5))
    n = 2 * int(np.ceil(r)) + 1
    yy, xx = np.mgrid[:n, :n] - n // 2
    k = (np.hypot(xx, yy) <= r).astype(np.float32)
    return cv2.filter2D(img, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)


def _jpeg(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    q = int(rng.integers(10, 36))
    ok, buf = cv2.imencode(".jpg", img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, q])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])


def _h264(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    import io

    import av

    h, w = img.shape[:2]
    pw, ph = w + (w % 2), h + (h % 2)  # yuv420p needs even sizes
    padded = cv2.copyMakeBorder(img, 0, ph - h, 0, pw - w, cv2.BORDER_REPLICATE)
    crf = int(rng.integers(34, 44))
    buf = io.BytesIO()
    with av.open(buf, "w", format="h264") as out:
        st = out.add_stream("libx264", rate=25)
        st.width, st.height, st.pix_fmt = pw, ph, "yuv420p"
        st.options = {"crf": str(crf), "preset": "ultrafast", "threads": "1"}
        frame = av.VideoFrame.from_ndarray(padded, format="rgb24")
        for pkt in st.encode(frame):
            out.mux(pkt)
        for pkt in st.encode(None):
            out.mux(pkt)
    buf.seek(0)
    with av.open(buf, "r", format="h264") as inp:
        dec = next(inp.decode(video=0)).to_ndarray(format="rgb24")
    return np.ascontiguousarray(dec[:h, :w])


def _grey(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:  # noqa: ARG001 - one signature for all
    g = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(np.repeat(g[..., None], 3, axis=2))


def _vignetting(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = img.shape[:2]
    corner = float(rng.uniform(0.35, 0.6))
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    cx, cy = w / 2 + float(rng.uniform(-0.1, 0.1)) * w, h / 2 + float(rng.uniform(-0.1, 0.1)) * h
    r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / (0.25 * (w * w + h * h))
    gain = 1.0 - (1.0 - corner) * np.clip(r2, 0, 1.5) ** 1.5
    return np.clip(img.astype(np.float32) * gain[..., None], 0, 255).round().astype(np.uint8)


def _low_res(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = img.shape[:2]
    s = float(rng.uniform(0.25, 0.5))
    small = cv2.resize(img, (max(8, round(w * s)), max(8, round(h * s))), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def _haze(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    t = float(rng.uniform(0.35, 0.6))
    air = np.array([200.0, 205.0, 215.0], np.float32) * float(rng.uniform(0.85, 1.05))
    return np.clip(img.astype(np.float32) * t + air * (1 - t), 0, 255).round().astype(np.uint8)


def _glare(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = img.shape[:2]
    cx, cy = float(rng.uniform(-0.2, 1.2)) * w, float(rng.uniform(-0.3, 0.5)) * h
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    d = np.hypot(xx - cx, yy - cy) / max(h, w)
    bloom = 255.0 * (float(rng.uniform(0.5, 1.0)) * np.exp(-(d / 0.12) ** 2) + float(rng.uniform(0.15, 0.35))
                     * np.exp(-d / 0.5))
    return np.clip(img.astype(np.float32) + bloom[..., None] * np.array([1.0, 0.97, 0.9], np.float32), 0,
                   255).round().astype(np.uint8)


def _lens_dirt(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = img.shape[:2]
    layer = np.zeros((h, w), np.float32)
    for _ in range(int(rng.integers(6, 16))):
        c = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
        r = int(rng.uniform(0.01, 0.05) * max(h, w)) + 1
        cv2.circle(layer, c, r, float(rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.6)), -1)
    layer = cv2.GaussianBlur(layer, (0, 0), 0.01 * max(h, w) + 1.0)
    x = img.astype(np.float32)
    x = np.where(layer[..., None] < 0, x * (1 + layer[..., None]), x + (255 - x) * layer[..., None])
    return np.clip(x, 0, 255).round().astype(np.uint8)


def _streaks(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = img.shape[:2]
    layer = np.zeros((h, w), np.float32)
    for _ in range(int(rng.integers(8, 25))):
        x0, y0 = float(rng.uniform(0, w)), float(rng.uniform(-0.2, 0.8)) * h
        length = float(rng.uniform(0.2, 0.7)) * h
        ang = np.radians(float(rng.uniform(-15, 15)))
        x1, y1 = x0 + length * np.sin(ang), y0 + length * np.cos(ang)
        cv2.line(layer, (int(x0), int(y0)), (int(x1), int(y1)), float(rng.uniform(0.25, 0.6)), 1, cv2.LINE_AA)
    layer = cv2.GaussianBlur(layer, (0, 0), 0.7)
    x = img.astype(np.float32)
    return np.clip(x + (255 - x) * layer[..., None], 0, 255).round().astype(np.uint8)


AUGMENTATIONS: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    "noise": _noise, "motion_blur": _motion_blur, "defocus": _defocus, "jpeg": _jpeg, "h264": _h264,
    "grey": _grey, "vignetting": _vignetting, "low_res": _low_res, "haze": _haze, "glare": _glare,
    "lens_dirt": _lens_dirt, "streaks": _streaks,
}


def augment(image: np.ndarray, name: str, rng: np.random.Generator) -> np.ndarray:
    """``image`` (``(h, w, 3)`` uint8 RGB) degraded by the named class (see the module docstring)."""
    if name not in AUGMENTATIONS:
        raise ValueError(f"unknown augmentation {name!r}; choose from {', '.join(AUGMENTATIONS)}")
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"augment expects an (h, w, 3) uint8 RGB image, got {image.shape} {image.dtype}")
    out = AUGMENTATIONS[name](np.ascontiguousarray(image), rng)
    assert out.shape == image.shape and out.dtype == np.uint8
    return out
