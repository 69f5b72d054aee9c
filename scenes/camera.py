"""The camera's image model, applied to a rendered pinhole frame: radial distortion, the
aircraft's nose in the view of a nose camera, motion blur and sensor noise. Seeded.

Distortion: the renderer draws a pinhole image on a canvas large enough to cover the distorted
field of view (``render_canvas``); ``apply_image_model`` then resamples it into the distorted
image with OpenCV's radial model (k1, k2), exactly the model ``geometry.project_points`` uses.

Nose occlusion: the silhouette is fixed in the camera (it is part of the airframe). Its top is
``nose_top_deg`` below the optical axis at the centre and it falls away to the sides like the
outline of a nose cone, so a steep approach brings the runway down behind it — why the paper
found detection unreliable near the threshold below 6° without a belly camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

from scenes.types import CameraIntrinsics, CameraModel, Frame, SurfaceId

NOSE_CURVATURE_PER_DEG = 0.035  # how fast the silhouette falls away from the centre (deg/deg²)
NOSE_DEPTH_M = 1.5


@dataclass(frozen=True)
class Canvas:
    """What the renderer draws: pinhole intrinsics, and the maps from it to the real image."""

    intrinsics: CameraIntrinsics
    map_x: np.ndarray | None = None  # (H, W) float32 canvas x for each output pixel
    map_y: np.ndarray | None = None


def undistort_normalised(xy: np.ndarray, k1: float, k2: float, iterations: int = 25) -> np.ndarray:
    """(..., 2) distorted normalised coordinates → pinhole ones (fixed-point inversion)."""
    xu = np.array(xy, dtype=np.float64)
    for _ in range(iterations):
        r2 = np.sum(xu * xu, axis=-1, keepdims=True)
        xu = xy / (1 + k1 * r2 + k2 * r2 * r2)
    return xu


@lru_cache(maxsize=8)
def render_canvas(intr: CameraIntrinsics) -> Canvas:
    """The pinhole canvas for ``intr``: itself when undistorted, else padded to cover the view."""
    if not intr.distorted:
        return Canvas(intr)
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
    xd = np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy], axis=-1)
    xu = undistort_normalised(xd, intr.k1, intr.k2)
    cu = intr.fx * xu[..., 0] + intr.cx
    cv = intr.fy * xu[..., 1] + intr.cy
    pad_x = int(math.ceil(max(0.0, -cu.min(), cu.max() - (intr.width - 1)))) + 2
    pad_y = int(math.ceil(max(0.0, -cv.min(), cv.max() - (intr.height - 1)))) + 2
    canvas = CameraIntrinsics(
        intr.width + 2 * pad_x, intr.height + 2 * pad_y, intr.fx, intr.fy, intr.cx + pad_x, intr.cy + pad_y
    )
    return Canvas(canvas, (cu + pad_x).astype(np.float32), (cv + pad_y).astype(np.float32))


@lru_cache(maxsize=8)
def nose_coverage(intr: CameraIntrinsics, nose_top_deg: float) -> np.ndarray:
    """(H, W) float32 in [0, 1]: how much of each pixel the nose covers (0.5 on the outline)."""
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
    return nose_coverage_at(np.stack([uu, vv], axis=-1), intr, nose_top_deg).astype(np.float32)


def nose_coverage_at(uv: np.ndarray, intr: CameraIntrinsics, nose_top_deg: float) -> np.ndarray:
    """(..., 2) pixels (u, v) of the final image → (...,) nose coverage in [0, 1]."""
    uv = np.asarray(uv, dtype=np.float64)
    xd = np.stack([(uv[..., 0] - intr.cx) / intr.fx, (uv[..., 1] - intr.cy) / intr.fy], axis=-1)
    xu = undistort_normalised(xd, intr.k1, intr.k2) if intr.distorted else xd
    ax = np.degrees(np.arctan(xu[..., 0]))
    ay = np.degrees(np.arctan(xu[..., 1]))
    edge = nose_top_deg + NOSE_CURVATURE_PER_DEG * ax * ax
    px_per_deg = intr.fy * math.pi / 180.0
    return np.clip(0.5 + (ay - edge) * px_per_deg, 0.0, 1.0)


def _nose_image(intr: CameraIntrinsics, nose_top_deg: float, grey: float) -> np.ndarray:
    """(H, W, 3) float32 shaded airframe: painted grey, darker to the sides and at the bottom."""
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float32), np.arange(intr.height, dtype=np.float32))
    sx = np.abs(uu - intr.cx) / intr.width
    sy = (vv - intr.cy) / intr.height
    shade = (1.0 - 0.9 * sx * sx) * (1.0 - 0.35 * np.clip(sy, 0, 1))
    highlight = np.exp(-(((sx - 0.08) / 0.05) ** 2)) * 0.15
    base = np.array([0.93, 0.94, 0.96], np.float32) * 255.0 * grey
    return (shade + highlight)[..., None] * base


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


def apply_image_model(frame: Frame, intr: CameraIntrinsics, canvas: Canvas, model: CameraModel, seed: int) -> Frame:
    """Pinhole render on ``canvas`` → the camera's image: distortion, nose, blur, noise."""
    rgb, ids, depth = frame.rgb, frame.ids, frame.depth
    if canvas.map_x is not None:
        rgb = cv2.remap(rgb, canvas.map_x, canvas.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if ids is not None:
            ids = cv2.remap(ids, canvas.map_x, canvas.map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        if depth is not None:
            depth = cv2.remap(depth, canvas.map_x, canvas.map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    if model.mount == "nose":
        cov = nose_coverage(intr, model.nose_top_deg)
        grey = float(frame.meta.get("airframe_grey", 0.75))
        nose = _nose_image(intr, model.nose_top_deg, grey)
        a = cov[..., None]
        rgb = np.clip(rgb * (1 - a) + nose * a + 0.5, 0, 255).astype(np.uint8)
        hidden = cov >= 0.5
        if ids is not None:
            ids = np.where(hidden, np.uint8(SurfaceId.AIRFRAME), ids)
        if depth is not None:
            depth = np.where(hidden, np.float32(NOSE_DEPTH_M), depth)
    if model.motion_blur_px >= 1.0:
        rgb = motion_blur(rgb, model.motion_blur_px, model.motion_blur_angle_deg)
    if model.noise_sigma > 0:
        rng = np.random.default_rng([seed, 0x5EED])
        noise = rng.standard_normal(rgb.shape, dtype=np.float32) * np.float32(model.noise_sigma)
        rgb = np.clip(rgb + noise + 0.5, 0, 255).astype(np.uint8)
    return replace(frame, rgb=np.ascontiguousarray(rgb), ids=ids, depth=depth)
