"""Synthetic approach frames with exact truth, for the vision tests and benchmark.

A runway (asphalt grey, white threshold stripes, side stripes and centreline dashes) lies on a
grass plane (tileable multi-octave noise, seeded), seen by a pinhole camera from an approach
pose. Pixels are ray-traced onto the ground plane at 2x and area-downsampled, with a texture
pyramid picked by pixel footprint so distant grass does not alias. The truth (runway polygon,
sidelines, offset, heading error) comes from the same camera model.

World frame: x to the right of the runway (as seen on approach), y along the landing
direction, z up; the landing threshold centre is the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter

from vision.geometry import camera_up_vector, line_from_points
from vision.types import Intrinsics, Line, Telemetry

TEX_N = 1024  # texels per side of the tileable grass texture
TEX_RES_M = 0.25  # metres per texel


@dataclass(frozen=True)
class Approach:
    distance_m: float = 1000.0  # along the runway axis, camera to threshold
    glide_deg: float = 6.0  # height = distance * tan(glide)
    lateral_m: float = 0.0  # camera right of the centreline
    yaw_deg: float = 0.0  # heading relative to the runway, nose right positive
    pitch_deg: float | None = None  # None: nose down along the glide
    roll_deg: float = 0.0
    mount_pitch_deg: float = 0.0
    width_m: float = 45.0
    length_m: float = 2000.0

    @property
    def height_m(self) -> float:
        return self.distance_m * math.tan(math.radians(self.glide_deg))

    @property
    def pitch(self) -> float:
        return -self.glide_deg if self.pitch_deg is None else self.pitch_deg


@dataclass(frozen=True)
class Look:
    """What the runway and its surroundings look like (the defaults: the standard scene).

    ``centreline``: "dashed" (ICAO dashes), "solid" or "none", ``centreline_width_m`` wide.
    ``shoulder_m``: a paved shoulder this wide outside each sideline, of grey ``shoulder_shade``.
    ``pad_m``/``pad_length_m``: a turn pad widening the pavement on the right from the threshold.
    ``runway_shade``: asphalt grey; ``grass_gain``: multiplies the grass colour.
    """

    side_stripes: bool = True
    centreline: str = "dashed"
    centreline_width_m: float = 0.9
    shoulder_m: float = 0.0
    shoulder_shade: float = 0.55
    pad_m: float = 0.0
    pad_length_m: float = 0.0
    runway_shade: float = 0.33
    grass_gain: float = 1.0


@dataclass(frozen=True)
class SynthFrame:
    image: np.ndarray  # (H, W, 3) uint8 BGR
    intrinsics: Intrinsics
    polygon: np.ndarray  # (4, 2) near-left, near-right, far-right, far-left (px)
    left: Line
    right: Line
    approach: Approach

    @property
    def telemetry(self) -> Telemetry:
        a = self.approach
        return Telemetry(a.roll_deg, a.pitch, a.height_m)


def camera_rotation(a: Approach) -> np.ndarray:
    """(3, 3) world_from_camera: columns are the camera x, y, z axes in the world."""
    psi, th, phi, b = (math.radians(v) for v in (a.yaw_deg, a.pitch, a.roll_deg, a.mount_pitch_deg))
    fwd = np.array([math.sin(psi), math.cos(psi), 0.0])
    right = np.array([math.cos(psi), -math.sin(psi), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    fwd, down = math.cos(th) * fwd - math.sin(th) * down, math.cos(th) * down + math.sin(th) * fwd
    right, down = math.cos(phi) * right + math.sin(phi) * down, math.cos(phi) * down - math.sin(phi) * right
    cx = right
    cy = -math.sin(b) * fwd + math.cos(b) * down
    cz = math.cos(b) * fwd + math.sin(b) * down
    return np.stack([cx, cy, cz], axis=1)


def camera_centre(a: Approach) -> np.ndarray:
    return np.array([a.lateral_m, -a.distance_m, a.height_m])


def project(a: Approach, intr: Intrinsics, pts_w: np.ndarray) -> np.ndarray:
    """(N, 3) world points -> (N, 2) pixels."""
    R, C = camera_rotation(a), camera_centre(a)
    pc = (np.asarray(pts_w, dtype=np.float64) - C) @ R  # = R^T (p - C) row-wise
    uvw = pc @ intr.K.T
    return uvw[:, :2] / uvw[:, 2:3]


@lru_cache(maxsize=4)
def grass_pyramid(seed: int) -> tuple[np.ndarray, ...]:
    """Tileable grass texture (float32 in ~[0, 1]) and blurred levels 1, 2, 4, 8, 16 texels."""
    rng = np.random.default_rng(seed)
    tex = np.zeros((TEX_N, TEX_N), np.float64)
    for sigma, amp in ((64, 0.45), (16, 0.35), (4, 0.35), (1.5, 0.3), (0.6, 0.15)):
        n = gaussian_filter(rng.normal(0, 1, (TEX_N, TEX_N)), sigma, mode="wrap")
        tex += amp * n / n.std()
    tex = 0.5 + 0.18 * tex
    levels = [tex.astype(np.float32)]
    for s in (1, 2, 4, 8, 16):
        levels.append(gaussian_filter(tex, s, mode="wrap").astype(np.float32))
    return tuple(levels)


def _sample(tex: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Bilinear, wrapped texture lookup at (N,) ground points; remap wants 2-D maps < 32767 a side."""
    n = x_m.size
    cols = 4096
    pad = (-n) % cols
    mx = np.pad((x_m / TEX_RES_M).astype(np.float32), (0, pad)).reshape(-1, cols)
    my = np.pad((y_m / TEX_RES_M).astype(np.float32), (0, pad)).reshape(-1, cols)
    return cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).reshape(-1)[:n]


def markings(a: Approach, x: np.ndarray, y: np.ndarray, look: Look = Look()) -> np.ndarray:
    """Boolean: white paint at ground points (x, y) on the runway."""
    ax = np.abs(x)
    half = a.width_m / 2
    thr = (y > 6) & (y < 36) & (ax > 1.5) & (ax < half - 1.5) & (((ax - 1.5) % 3.6) < 1.8)
    centre = (ax < look.centreline_width_m / 2) & (y > 60) & (y < a.length_m - 60)
    if look.centreline == "dashed":
        centre &= ((y - 60) % 50) < 30
    elif look.centreline == "none":
        centre &= False
    paint = thr | centre
    if look.side_stripes:
        paint |= ax > half - 0.9  # ICAO: side stripes 0.9 m wide, outer edge on the runway edge
    return paint


def fields(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Brightness factor of farmland around the airfield: a skewed grid of 90 x 140 m plots,
    each with its own shade (seeded hash), and a uniform mown strip 75 m either side of the
    runway axis."""
    xs, ys = x + 0.2 * y, y - 0.1 * x
    ci = np.floor(xs / 90.0).astype(np.int64)
    cj = np.floor(ys / 140.0).astype(np.int64)
    hsh = (ci * 73856093 ^ cj * 19349663 ^ seed * 83492791) & 0xFFFF
    shade = 0.7 + 0.6 * (hsh.astype(np.float32) / 0xFFFF)
    return np.where(np.abs(x) < 75.0, 1.0, shade).astype(np.float32)


def pavements(a: Approach, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(taxiway/apron asphalt, buildings) masks around the runway: a parallel taxiway 120 m to
    the right with two links, an apron and a row of hangars beyond it."""
    hw = a.width_m / 2
    tx = hw + 120.0
    taxi = (np.abs(x - tx) < 9) & (y > -60) & (y < a.length_m + 60)
    links = (x > hw) & (x < tx) & ((np.abs(y - 150) < 10) | (np.abs(y - a.length_m + 150) < 10))
    apron = (x > tx + 9) & (x < tx + 160) & (y > 500) & (y < 800)
    bld = (x > tx + 180) & (x < tx + 230) & (y > 450) & (y < 900) & (((y - 450) % 90) < 60)
    return taxi | links | apron, bld



# Small runways at 320x240 (15-45 m wide, 300-900 m out): the sub-pixel refit's cases (tests and bench).
SMALL_RUNWAY_POSES = (
    Approach(distance_m=700, width_m=45),
    Approach(distance_m=900, width_m=45, lateral_m=5, glide_deg=4),
    Approach(distance_m=400, width_m=20),
    Approach(distance_m=500, width_m=18, lateral_m=3, glide_deg=5, yaw_deg=1),
    Approach(distance_m=300, width_m=15),
    Approach(distance_m=600, width_m=30, lateral_m=-4, glide_deg=5, yaw_deg=-1),
    Approach(distance_m=800, width_m=45, lateral_m=8, glide_deg=5, yaw_deg=2),
)


def render(a: Approach, width: int = 640, height: int = 360, hfov_deg: float = 60.0, seed: int = 0,
           noise: float = 2.0, ss: int = 2, look: Look = Look()) -> SynthFrame:
    """One frame and its truth."""
    intr = Intrinsics.from_fov(width, height, hfov_deg)
    big = intr.scaled(ss)
    R, C = camera_rotation(a), camera_centre(a)
    # ray direction per pixel in the world: R K^-1 (u, v, 1), linear in (u, v)
    M = (R @ np.linalg.inv(big.K)).astype(np.float32)
    u = np.arange(big.width, dtype=np.float32)[None, :]
    v = np.arange(big.height, dtype=np.float32)[:, None]
    rx = M[0, 0] * u + M[0, 1] * v + M[0, 2]
    ry = M[1, 0] * u + M[1, 1] * v + M[1, 2]
    rz = M[2, 0] * u + M[2, 1] * v + M[2, 2]
    ground = rz < -1e-6
    gi = np.nonzero(ground)
    rx, ry, rz = rx[gi], ry[gi], rz[gi]
    t = -np.float32(C[2]) / rz
    x = np.float32(C[0]) + t * rx
    y = np.float32(C[1]) + t * ry
    # footprint of one pixel on the ground (m): range / f / sin(grazing angle)
    norm = np.sqrt(rx * rx + ry * ry + rz * rz)
    foot = (t * norm) / np.float32(big.K[0, 0]) / np.clip(-rz / norm, 1e-3, 1.0)
    level = np.clip(np.log2(np.maximum(foot / TEX_RES_M, 1.0)), 0, 5)
    pyr = grass_pyramid(seed)
    lo = np.floor(level).astype(np.int32)
    frac = (level - lo).astype(np.float32)
    tex = np.zeros(x.shape, np.float32)
    for k in range(6):
        for sel, w in ((lo == k, 1 - frac), (lo + 1 == k, frac)):
            if sel.any():
                tex[sel] += w[sel] * _sample(pyr[k], x[sel], y[sel])
    on_rwy = (np.abs(x) <= a.width_m / 2) & (y >= 0) & (y <= a.length_m)
    paint = on_rwy & markings(a, x, y, look)
    shade = fields(x, y, seed)
    col = np.stack([0.25 + 0.2 * tex, 0.45 + 0.45 * tex, 0.3 + 0.3 * tex], axis=-1) * shade[:, None]  # BGR
    if look.grass_gain != 1.0:
        col *= np.float32(look.grass_gain)
    pave, bld = pavements(a, x, y)
    col[pave] = (0.42 + 0.15 * (tex[pave] - 0.5))[:, None]
    col[bld] = np.array([0.62, 0.6, 0.66], np.float32) + 0.1 * (tex[bld, None] - 0.5)
    if look.shoulder_m > 0:
        sh = (np.abs(x) <= a.width_m / 2 + look.shoulder_m) & (y >= 0) & (y <= a.length_m) & ~on_rwy
        col[sh] = (look.shoulder_shade + 0.1 * (tex[sh] - 0.5))[:, None]
    if look.pad_m > 0:
        pad = (x > a.width_m / 2) & (x <= a.width_m / 2 + look.pad_m) & (y >= 0) & (y <= look.pad_length_m)
        col[pad] = (look.runway_shade + 0.15 * (tex[pad] - 0.5))[:, None]
    col[on_rwy] = (look.runway_shade + 0.15 * (tex[on_rwy] - 0.5))[:, None]
    col[paint] = (0.85 + 0.05 * tex[paint])[:, None]
    vv = np.broadcast_to(v / big.height, (big.height, big.width))
    img = np.stack([0.85 - 0.2 * vv, 0.75 - 0.1 * vv, 0.65 + 0 * vv], axis=-1).astype(np.float32)  # sky
    img[gi] = col
    img = cv2.resize(img * 255, (width, height), interpolation=cv2.INTER_AREA)
    img += np.random.default_rng(seed + 1).normal(0, noise, img.shape).astype(np.float32)
    image = np.clip(img, 0, 255).astype(np.uint8)
    hw = a.width_m / 2
    corners_w = np.array([[-hw, 0, 0], [hw, 0, 0], [hw, a.length_m, 0], [-hw, a.length_m, 0]], float)
    poly = project(a, intr, corners_w)
    left = line_from_points(poly[0], poly[3])
    right = line_from_points(poly[1], poly[2])
    return SynthFrame(image, intr, poly, left, right, a)


def up_vector(a: Approach) -> np.ndarray:
    return camera_up_vector(a.roll_deg, a.pitch, a.mount_pitch_deg)


def reference_approaches(n: int = 12) -> list[Approach]:
    """``n`` varied approach poses for a reference bank (deterministic)."""
    out = []
    for k in range(n):
        f = k / max(n - 1, 1)
        out.append(Approach(distance_m=450 + 1150 * f, glide_deg=3.0 + 4.0 * ((k * 7) % n) / n,
                            lateral_m=-25 + 50 * ((k * 5) % n) / n, yaw_deg=-3 + 6 * ((k * 3) % n) / n,
                            roll_deg=-3 + 6 * ((k * 11) % n) / n))
    return out


@lru_cache(maxsize=8)
def reference_frames(width: int = 640, height: int = 360, n: int = 12) -> tuple[SynthFrame, ...]:
    """The reference views of :func:`reference_approaches`, rendered once per session."""
    return tuple(render(a, width, height) for a in reference_approaches(n))


@lru_cache(maxsize=8)
def reference_bank(width: int = 640, height: int = 360, detector: str = "surf", n: int = 12,
                   work_scale: float | None = None):
    """A :class:`vision.references.ReferenceBank` of those views (built once per session); detection at
    640x360 whatever the frame size (work_scale 640 / width) unless given."""
    from vision.references import ReferenceBank

    refs = reference_frames(width, height, n)
    scale = min(1.0, 640 / width) if work_scale is None else work_scale
    return ReferenceBank.build([f.image for f in refs], [f.polygon for f in refs], detector=detector,
                               work_scale=scale, meta={"airport": "SYNTH", "runway": "36"})


@lru_cache(maxsize=1)
def blind_bank():
    """A one-reference bank of blurred noise at 640x360: it matches no runway frame (as a rendered bank
    close in, in fog), for what the pipeline does when the bank fails."""
    import cv2

    from vision.references import ReferenceBank

    rng = np.random.default_rng(11)
    img = cv2.GaussianBlur(rng.integers(0, 255, (360, 640), dtype=np.uint8), (0, 0), 1.5)
    poly = np.array([[200.0, 300], [440, 300], [360, 120], [280, 120]])
    return ReferenceBank.build([img], [poly], detector="surf", work_scale=1.0)
