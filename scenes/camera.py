"""The camera's image model, applied to a rendered pinhole frame: radial distortion, the
aircraft's nose in the view of a nose camera, motion blur and sensor noise. Seeded.

Distortion: the renderer draws a pinhole image on a canvas large enough to cover the distorted
field of view (``render_canvas``); ``apply_image_model`` then resamples it into the distorted
image with OpenCV's radial model (k1, k2), exactly the model ``geometry.project_points`` uses.

Nose occlusion: the silhouette is fixed in the camera (it is part of the airframe). Its top is
``nose_top_deg`` below the optical axis at the centre and it falls away to the sides like the
outline of a nose cone, so a steep approach brings the runway down behind it — why the paper
found detection unreliable near the threshold below 6° without a belly camera. Where the nose is
and how it is shaded is fixed per intrinsics, so it is computed once (``_nose_mask``); per frame
only the pixels it covers are written, and only its anti-aliased outline is blended (the bytes of
the whole-frame blend ``rgb (1 - a) + nose a``). The renderer does not shade the canvas pixels
the nose hides entirely (``nose_hidden_canvas``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import cv2
import numpy as np

from scenes import lens, sensor
from scenes.types import CameraIntrinsics, CameraModel, Frame, SurfaceId
from scenes.windscreen import apply_windscreen

NOSE_CURVATURE_PER_DEG = 0.035  # how fast the silhouette falls away from the centre (deg/deg²)
NOSE_DEPTH_M = 1.5
WINDSCREEN_DEPTH_M = 0.4  # the wiper blade on the glass


@dataclass(frozen=True)
class Canvas:
    """What the renderer draws: pinhole intrinsics, and the maps from it to the real image."""

    intrinsics: CameraIntrinsics
    map_x: np.ndarray | None = None  # (H, W) float32 canvas x for each output pixel
    map_y: np.ndarray | None = None


def undistort_normalised(xy: np.ndarray, k1: float, k2: float, iterations: int = 25) -> np.ndarray:
    """(..., 2) distorted normalised coordinates → pinhole ones, radial k1, k2 (fixed-point inversion)."""
    return lens.undistort(xy, "brown", (k1, k2, 0.0, 0.0, 0.0), iterations)


FISHEYE_MAX_OFF_AXIS_DEG = 80.0  # a pinhole canvas covers rays up to this far off the axis
CANVAS_MAX_AREA = 3.0  # a fisheye's canvas has at most this many times the image's pixels ...
CANVAS_MIN_CAP_PX = 1280 * 960  # ... or this many, whichever is more (small sensors keep their centre)


@lru_cache(maxsize=8)
def render_canvas(intr: CameraIntrinsics) -> Canvas:
    """The pinhole canvas for ``intr``: itself when undistorted, else padded to cover the view.

    Brown: the same focal length, padded. Fisheye: a wider pinhole, centred, with the fisheye's
    focal length (so the centre keeps its resolution) unless that canvas would exceed
    ``CANVAS_MAX_AREA`` times the image (or ``CANVAS_MIN_CAP_PX``), when the focal length shrinks
    to fit; the image is then remapped from it (``apply_image_model``). Rays beyond
    ``FISHEYE_MAX_OFF_AXIS_DEG`` cannot be drawn on one pinhole canvas: such a lens is refused with
    the field it asks for.
    """
    if not intr.distorted:
        return Canvas(intr)
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
    xd = np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy], axis=-1)
    if intr.model == "fisheye":
        return _fisheye_canvas(intr, xd)
    xu = lens.undistort(xd, intr.model, intr.lens_coeffs)
    cu = intr.fx * xu[..., 0] + intr.cx
    cv = intr.fy * xu[..., 1] + intr.cy
    pad_x = int(math.ceil(max(0.0, -cu.min(), cu.max() - (intr.width - 1)))) + 2
    pad_y = int(math.ceil(max(0.0, -cv.min(), cv.max() - (intr.height - 1)))) + 2
    canvas = CameraIntrinsics(
        intr.width + 2 * pad_x, intr.height + 2 * pad_y, intr.fx, intr.fy, intr.cx + pad_x, intr.cy + pad_y
    )
    return Canvas(canvas, (cu + pad_x).astype(np.float32), (cv + pad_y).astype(np.float32))


def _fisheye_canvas(intr: CameraIntrinsics, xd: np.ndarray) -> Canvas:
    k = intr.lens_coeffs
    theta = lens.fisheye_theta(np.hypot(xd[..., 0], xd[..., 1]), k)
    widest = float(np.degrees(theta.max()))
    if not math.isfinite(widest) or widest > FISHEYE_MAX_OFF_AXIS_DEG:
        raise ValueError(
            f"fisheye lens: the image corners are {widest:.0f}° off the axis; the renderer draws at most "
            f"{FISHEYE_MAX_OFF_AXIS_DEG:.0f}° (a {2 * FISHEYE_MAX_OFF_AXIS_DEG:.0f}° diagonal field) on its pinhole "
            "canvas: use a narrower hfov_deg or a smaller image"
        )
    xu = lens.undistort(xd, "fisheye", k)
    ex, ey = float(np.abs(xu[..., 0]).max()), float(np.abs(xu[..., 1]).max())
    scale = 1.0

    def size(s: float) -> tuple[int, int]:
        return 2 * int(math.ceil(intr.fx * s * ex)) + 5, 2 * int(math.ceil(intr.fy * s * ey)) + 5

    w, h = size(scale)
    cap = max(CANVAS_MAX_AREA * intr.width * intr.height, CANVAS_MIN_CAP_PX)
    if w * h > cap:
        scale = math.sqrt(cap / (w * h))
        w, h = size(scale)
    fx, fy = intr.fx * scale, intr.fy * scale
    cx, cy = (w - 1) / 2, (h - 1) / 2
    canvas = CameraIntrinsics(w, h, fx, fy, cx, cy)
    cu = fx * xu[..., 0] + cx
    cv = fy * xu[..., 1] + cy
    return Canvas(canvas, cu.astype(np.float32), cv.astype(np.float32))


@lru_cache(maxsize=8)
def nose_coverage(intr: CameraIntrinsics, nose_top_deg: float) -> np.ndarray:
    """(H, W) float32 in [0, 1]: how much of each pixel the nose covers (0.5 on the outline)."""
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
    return nose_coverage_at(np.stack([uu, vv], axis=-1), intr, nose_top_deg).astype(np.float32)


def nose_coverage_at(uv: np.ndarray, intr: CameraIntrinsics, nose_top_deg: float) -> np.ndarray:
    """(..., 2) pixels (u, v) of the final image → (...,) nose coverage in [0, 1]."""
    uv = np.asarray(uv, dtype=np.float64)
    xd = np.stack([(uv[..., 0] - intr.cx) / intr.fx, (uv[..., 1] - intr.cy) / intr.fy], axis=-1)
    xu = lens.undistort(xd, intr.model, intr.lens_coeffs) if intr.distorted else xd
    ax = np.degrees(np.arctan(xu[..., 0]))
    ay = np.degrees(np.arctan(xu[..., 1]))
    edge = nose_top_deg + NOSE_CURVATURE_PER_DEG * ax * ax
    px_per_deg = intr.fy * math.pi / 180.0
    return np.clip(0.5 + (ay - edge) * px_per_deg, 0.0, 1.0)


def _nose_image(intr: CameraIntrinsics, nose_top_deg: float, grey: float) -> np.ndarray:
    """(H, W, 3) float32 shaded airframe: painted grey, darker to the sides and at the bottom."""
    return _nose_shade(intr)[..., None] * _nose_base(grey)


def _nose_base(grey: float) -> np.ndarray:
    return np.array([0.93, 0.94, 0.96], np.float32) * 255.0 * grey


@lru_cache(maxsize=8)
def _nose_shade(intr: CameraIntrinsics) -> np.ndarray:
    """(H, W) float32 shading of the airframe, before its paint colour (constant per intrinsics)."""
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float32), np.arange(intr.height, dtype=np.float32))
    sx = np.abs(uu - intr.cx) / intr.width
    sy = (vv - intr.cy) / intr.height
    shade = (1.0 - 0.9 * sx * sx) * (1.0 - 0.35 * np.clip(sy, 0, 1))
    highlight = np.exp(-(((sx - 0.08) / 0.05) ** 2)) * 0.15
    out = shade + highlight
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class _NoseMask:
    """Where the nose is, precomputed per (intrinsics, nose_top_deg).

    The blend ``rgb * (1 - a) + nose * a`` leaves a pixel with ``a == 0`` as it was and sets one
    with ``a == 1`` to the nose, so only the ``0 < a < 1`` outline needs the arithmetic; pixels are
    blended exactly as the whole-frame expression would (same float32 operations, same bytes).
    """

    spans: tuple[tuple[int, int, int], ...]  # fully covered (row, col0, col1), or () with full_idx
    full_idx: np.ndarray | None  # flat indices of fully covered pixels when they are not row spans
    full_shade: np.ndarray  # (F,) float32 shading of the fully covered pixels, in span order
    part_idx: np.ndarray  # (P,) flat indices of partly covered pixels
    part_a: np.ndarray  # (P, 1) float32 coverage
    part_shade: np.ndarray  # (P, 1) float32
    airframe: np.ndarray  # (H, W) bool, coverage >= 0.5: ids and depth say AIRFRAME
    _last: list = field(default_factory=list, compare=False)  # [(grey, uint8 (F, 3) nose)]

    def full_values(self, grey: float) -> np.ndarray:
        if self._last and self._last[0][0] == grey:
            return self._last[0][1]
        vals = np.multiply.outer(self.full_shade, _nose_base(grey))  # nose * 1 (+ rgb * 0)
        vals += 0.5
        vals = np.clip(vals, 0, 255, out=vals).astype(np.uint8)
        self._last[:] = [(grey, vals)]
        return vals


@lru_cache(maxsize=8)
def _nose_mask(intr: CameraIntrinsics, nose_top_deg: float) -> _NoseMask:
    cov = nose_coverage(intr, nose_top_deg)
    shade = _nose_shade(intr)
    full = cov == 1.0
    part = (cov > 0.0) & ~full
    spans: list[tuple[int, int, int]] = []
    contiguous = True
    for v in np.flatnonzero(full.any(axis=1)):
        cols = np.flatnonzero(full[v])
        if cols[-1] - cols[0] + 1 != len(cols):
            contiguous = False
            break
        spans.append((int(v), int(cols[0]), int(cols[-1]) + 1))
    if contiguous:
        full_shade = np.concatenate([shade[v, c0:c1] for v, c0, c1 in spans]) if spans else np.zeros(0, np.float32)
        full_idx = None
    else:
        spans, full_idx = [], np.flatnonzero(full)
        full_shade = shade.reshape(-1)[full_idx]
    part_idx = np.flatnonzero(part)
    return _NoseMask(
        tuple(spans), full_idx, full_shade.astype(np.float32), part_idx,
        cov.reshape(-1)[part_idx][:, None], shade.reshape(-1)[part_idx][:, None], cov >= 0.5,
    )


@lru_cache(maxsize=8)
def nose_hidden_canvas(intr: CameraIntrinsics, nose_top_deg: float) -> np.ndarray:
    """(H, W) bool on ``render_canvas(intr)``: canvas pixels nothing of which reaches the image,
    because every image pixel that samples them is covered entirely by the nose. The renderer
    does not shade them. With distortion a canvas pixel counts as seen when any image pixel not
    entirely covered samples within two pixels of it (bilinear remap, fixed-point coordinates)."""
    canvas = render_canvas(intr)
    full = nose_coverage(intr, nose_top_deg) == 1.0
    if canvas.map_x is None:
        out = full.copy()
    else:
        ci = canvas.intrinsics
        seen = np.zeros((ci.height, ci.width), bool)
        x0 = np.floor(canvas.map_x[~full]).astype(np.int64)
        y0 = np.floor(canvas.map_y[~full]).astype(np.int64)
        for dy in range(-1, 3):
            for dx in range(-1, 3):
                seen[np.clip(y0 + dy, 0, ci.height - 1), np.clip(x0 + dx, 0, ci.width - 1)] = True
        out = ~seen
    out.flags.writeable = False
    return out


def _draw_nose(rgb: np.ndarray, mask: _NoseMask, grey: float) -> None:
    """Composite the nose into ``rgb`` ((H, W, 3) uint8, C-contiguous) in place."""
    flat = rgb.reshape(-1, 3)
    if len(mask.part_idx):
        a = mask.part_a
        px = flat[mask.part_idx]
        nose = mask.part_shade * _nose_base(grey)
        flat[mask.part_idx] = np.clip(px * (1 - a) + nose * a + 0.5, 0, 255).astype(np.uint8)
    vals = mask.full_values(grey)
    if mask.full_idx is not None:
        flat[mask.full_idx] = vals
        return
    k = 0
    for v, c0, c1 in mask.spans:
        n = c1 - c0
        rgb[v, c0:c1] = vals[k:k + n]
        k += n


def motion_blur(rgb: np.ndarray, length_px: float, angle_deg: float) -> np.ndarray:
    """Linear motion blur of (H, W, 3) uint8 along ``angle_deg`` (0 = +x)."""
    if length_px < 1.0:
        return rgb
    n = int(math.ceil(length_px)) | 1
    k = np.zeros((n, n), np.float32)
    c = n // 2
    dx, dy = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    for s in np.linspace(-length_px / 2, length_px / 2, 4 * n):
        k[int(round(c + s * dy)), int(round(c + s * dx))] += 1.0
    return cv2.filter2D(rgb, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)


def apply_image_model(frame: Frame, intr: CameraIntrinsics, canvas: Canvas, model: CameraModel, seed: int,
                      *, inplace: bool = False, rain: float = 0.0, weather_seed: int = 0) -> Frame:
    """Pinhole render on ``canvas`` → the camera's image: distortion, nose, blur, the windscreen,
    the sensor's resolution and colour, noise, compression (``scenes.sensor``).

    ``intr`` is the camera the scene was drawn for: the sensor's own, or ``scaled(supersample)``
    of it. ``rain`` and ``weather_seed`` wet the windscreen. ``inplace``: the frame's arrays may
    be overwritten (the renderer passes frames it owns)."""
    rgb, ids, depth = frame.rgb, frame.ids, frame.depth
    owned = inplace
    if canvas.map_x is not None:
        rgb = cv2.remap(rgb, canvas.map_x, canvas.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        owned = True
        if ids is not None:
            ids = cv2.remap(ids, canvas.map_x, canvas.map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        if depth is not None:
            depth = cv2.remap(depth, canvas.map_x, canvas.map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    if model.mount == "nose":
        mask = _nose_mask(intr, model.nose_top_deg)
        grey = float(frame.meta.get("airframe_grey", 0.75))
        if not owned or not rgb.flags.c_contiguous:
            rgb = np.array(rgb, dtype=np.uint8, order="C")
            owned = True
        _draw_nose(rgb, mask, grey)
        if ids is not None:
            ids = np.where(mask.airframe, np.uint8(SurfaceId.AIRFRAME), ids)
        if depth is not None:
            depth = np.where(mask.airframe, np.float32(NOSE_DEPTH_M), depth)
    if model.motion_blur_px >= 1.0:
        rgb = motion_blur(rgb, model.motion_blur_px, model.motion_blur_angle_deg)
    if model.windscreen:
        rgb, blade = apply_windscreen(rgb, rain=rain, seed=weather_seed, frame_seed=seed,
                                      cockpit_light=float(frame.meta.get("airframe_grey", 0.75)),
                                      wiper_phase=model.wiper_phase)
        if blade is not None:
            on = blade >= 0.5
            if ids is not None:
                ids = np.where(on, np.uint8(SurfaceId.AIRFRAME), ids)
            if depth is not None:
                depth = np.where(on, np.float32(WINDSCREEN_DEPTH_M), depth)
    s = model.supersample
    if s > 1:
        rgb = sensor.area_downsample(rgb, s)
        ids = None if ids is None else sensor.centre_samples(ids, s)
        depth = None if depth is None else sensor.centre_samples(depth, s)
    grey_sensor = model.sensor == "grey"
    if grey_sensor:
        rgb = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    if model.noise_sigma > 0:
        rng = np.random.default_rng([seed, 0x5EED])
        noise = rng.standard_normal(rgb.shape, dtype=np.float32)
        noise *= np.float32(model.noise_sigma)
        noise += rgb  # rgb + noise + 0.5, summed in the same order
        noise += 0.5
        rgb = np.clip(noise, 0, 255, out=noise).astype(np.uint8)
    if grey_sensor:
        rgb = np.repeat(rgb[..., None], 3, axis=2)
    if model.compression != "none":
        rgb = sensor.compress(np.ascontiguousarray(rgb), model.compression, model.frame_rate_hz)
        if grey_sensor:  # a colour codec's chroma round trip can tint a grey frame by a level
            rgb = sensor.to_grey(rgb)
    return replace(frame, rgb=np.ascontiguousarray(rgb), ids=ids, depth=depth)
