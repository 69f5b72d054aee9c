"""Seeded procedural textures, built on the CPU with numpy/OpenCV and uploaded once per airport.

- ``runway_texture``: the paint of one runway rasterised in its own frame (RGBA8: R paint
  coverage, G tyre rubber, B slab joints / patches / cracks, A low-frequency staining; on unpaved
  runways G wheel tracks and B edge markers, see ``scenes.surfaces``).
- ``fields_texture``: the patchwork of fields around the airport (RGB8, one texel ≈ 16 m), with a
  mown-grass airfield around the runways.
- ``tileable_noise``: periodic noise for grass and pavement detail (no seams when repeated).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from scenes.markings import runway_markings
from scenes.surfaces import surface_look
from scenes.types import Airport, RunwayGeometry

MAX_TEXTURE_SIZE = 16384
FIELDS_EXTENT_M = 16_000.0  # side of the square the fields texture covers (it mirrors beyond)


def tileable_noise(size: int, scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """(size, size) float32 noise in [0, 1], periodic, with features of about ``scale_px``.

    White noise filtered in the Fourier domain is periodic by construction.
    """
    white = rng.standard_normal((size, size))
    f = np.fft.fftfreq(size)
    r = np.hypot(f[:, None], f[None, :]) * scale_px
    spectrum = np.fft.fft2(white) * np.exp(-(r**2) * 4.0) / (1.0 + (r * 2.0) ** 1.5)
    n = np.fft.ifft2(spectrum).real
    n = (n - n.mean()) / (n.std() * 6.0) + 0.5
    return np.clip(n, 0.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class RunwayTexture:
    """Texture data and how it maps onto the runway: texel (col, row) ↔ (right_m, along_m)."""

    rgba: np.ndarray  # (rows, cols, 4) uint8; row 0 at along_start_m
    along_start_m: float
    along_end_m: float
    width_m: float


def runway_texture(
    rwy: RunwayGeometry, seed: int, texel_m: float = 0.2, others: tuple[RunwayGeometry, ...] = ()
) -> RunwayTexture:
    """Rasterise the Annex 14 paint of ``rwy`` (anti-aliased) plus wear channels.

    Paved runways: R paint (the marks of the runway's class; ``others`` are the airport's other
    runways, for the class inference), G tyre rubber, B slab joints, patches and cracks, A stain.
    Unpaved runways (``scenes.surfaces``): R empty, G wheel tracks, B white edge markers, A stain
    (with mowing bands on grass).
    """
    rng = np.random.default_rng(seed)
    cols = int(min(512, max(64, 2 ** np.ceil(np.log2(rwy.width_m / texel_m)))))
    s0 = -rwy.displaced_threshold_m
    s1 = rwy.length_m - rwy.displaced_threshold_m
    rows = int(min(MAX_TEXTURE_SIZE, np.ceil((s1 - s0) / 0.25)))
    grid = _Grid(rows, cols, s0, cols / rwy.width_m, rows / (s1 - s0), rwy.width_m)
    paint = np.zeros((rows, cols), np.uint8)
    polys = runway_markings(rwy, others)
    if polys:
        cv2.fillPoly(paint, [grid.points(p) for p in polys], 255, lineType=cv2.LINE_AA, shift=_SHIFT)

    along = (np.arange(rows) + 0.5) / grid.px_per_m_s + s0
    right = ((np.arange(cols) + 0.5) / grid.px_per_m_t) - rwy.width_m / 2
    lda = rwy.landing_distance_available_m
    zone = np.exp(-(((along - 450.0) / 350.0) ** 2)) + np.exp(-(((lda - along - 450.0) / 350.0) ** 2))
    streak = tileable_noise(256, 6.0, rng)
    streak = cv2.resize(streak, (cols, rows), interpolation=cv2.INTER_LINEAR)
    # Wear that is not in today's pictures draws from its own generator, so the plain surfaces keep
    # their bytes: the airport's seed still decides it.
    wear_rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 1])
    if not rwy.paved:
        tracks = _wheel_tracks(zone, right, streak)
        markers = _edge_markers(grid, rwy)
        stain = tileable_noise(256, 24.0, rng)
        stain = cv2.resize(stain, (cols, rows), interpolation=cv2.INTER_LINEAR)
        if rwy.surface == "grass":
            stain = _mowing_bands(stain, right, wear_rng)
        rgba = np.dstack([paint, (tracks * 255).astype(np.uint8), markers, (stain * 255).astype(np.uint8)])
        return RunwayTexture(np.ascontiguousarray(rgba), s0, s1, rwy.width_m)

    # Tyre rubber: dark bands either side of the centreline in each touchdown zone.
    lanes = np.exp(-(((np.abs(right) - 3.5) / 3.0) ** 2))
    rubber = np.clip(zone[:, None] * lanes[None, :] * (0.4 + streak), 0, 1)
    worn = surface_look(rwy.surface).worn
    if worn:  # heavier and longer deposits, by the airport's traffic (seeded)
        gain = wear_rng.uniform(1.1, 1.8)
        long_zone = np.exp(-(((along - 550.0) / 550.0) ** 2)) + np.exp(-(((lda - along - 550.0) / 550.0) ** 2))
        rubber = np.clip(np.maximum(rubber * gain, 0.7 * long_zone[:, None] * lanes[None, :] * streak), 0, 1)

    # Joints and patches: concrete slabs (5 m × 7.5 m) or asphalt repair patches.
    joints = np.zeros((rows, cols), np.uint8)
    if rwy.surface.startswith("concrete"):
        for t in np.arange(-rwy.width_m / 2, rwy.width_m / 2, 5.0)[1:]:
            c = int((t + rwy.width_m / 2) * grid.px_per_m_t)
            joints[:, max(0, c - 1) : c + 1] = 160
        step = max(1, int(7.5 * grid.px_per_m_s))
        joints[::step, :] = 160
    if worn:
        for _ in range(int(rwy.length_m / 40)):
            r0 = int(rng.uniform(0, rows - 40))
            c0 = int(rng.uniform(0, cols - 20))
            h = int(rng.uniform(3, 30) * grid.px_per_m_s)
            w = int(rng.uniform(2, 12) * grid.px_per_m_t)
            joints[r0 : r0 + h, c0 : c0 + w] = int(rng.uniform(60, 255))
        _cracks(joints, grid, rwy, wear_rng)
    stain = tileable_noise(256, 24.0, rng)
    stain = cv2.resize(stain, (cols, rows), interpolation=cv2.INTER_LINEAR)
    rgba = np.dstack([paint, (rubber * 255).astype(np.uint8), joints, (stain * 255).astype(np.uint8)])
    return RunwayTexture(np.ascontiguousarray(rgba), s0, s1, rwy.width_m)


_SHIFT = 4  # fixed-point bits of the polygon coordinates handed to OpenCV
EDGE_MARKER_SPACING_M = 90.0  # unpaved runways: a flat marker every 90 m along each edge
EDGE_MARKER_LENGTH_M, EDGE_MARKER_WIDTH_M = 3.0, 1.0  # Annex 14 5.5: flat markers at least 1 m × 3 m


@dataclass(frozen=True)
class _Grid:
    """Texel grid of a runway texture: row ↔ along_m, column ↔ right_m."""

    rows: int
    cols: int
    s0: float  # along_m of row 0's top edge
    px_per_m_t: float
    px_per_m_s: float
    width_m: float

    def points(self, poly: np.ndarray) -> np.ndarray:
        """(N, 2) runway-frame (along, right) → fixed-point texel (x, y) for cv2 with ``_SHIFT``."""
        x = (poly[:, 1] + self.width_m / 2) * self.px_per_m_t - 0.5
        y = (poly[:, 0] - self.s0) * self.px_per_m_s - 0.5
        return np.round(np.column_stack([x, y]) * (1 << _SHIFT)).astype(np.int32)


def _wheel_tracks(zone: np.ndarray, right: np.ndarray, streak: np.ndarray) -> np.ndarray:
    """Worn lanes of light aircraft main gear (about 2 m either side of the centreline), along the
    whole strip and strongest in the touchdown zones; (rows, cols) in [0, 1]."""
    lanes = np.exp(-(((np.abs(right) - 1.8) / 1.2) ** 2)) + 0.5 * np.exp(-((right / 1.5) ** 2))
    return np.clip((0.35 + 0.65 * np.clip(zone, 0, 1))[:, None] * lanes[None, :] * (0.3 + streak), 0, 1)


def _edge_markers(grid: _Grid, rwy: RunwayGeometry) -> np.ndarray:
    """White flat markers along both edges of an unpaved runway, long side along the runway, from
    one end of the strip to the other (Annex 14 5.5: unpaved runway edge markers); uint8 coverage."""
    out = np.zeros((grid.rows, grid.cols), np.uint8)
    s_end = rwy.length_m - rwy.displaced_threshold_m
    h = rwy.width_m / 2
    inset = min(0.3, h / 10)
    width = min(EDGE_MARKER_WIDTH_M, h / 4)
    n = max(2, int(round((s_end - grid.s0) / EDGE_MARKER_SPACING_M)) + 1)
    polys = []
    for s in np.linspace(grid.s0 + 0.5, s_end - EDGE_MARKER_LENGTH_M - 0.5, n):
        for t0, t1 in ((h - inset - width, h - inset), (-h + inset, -h + inset + width)):
            polys.append(np.array([[s, t0], [s + EDGE_MARKER_LENGTH_M, t0],
                                   [s + EDGE_MARKER_LENGTH_M, t1], [s, t1]]))
    cv2.fillPoly(out, [grid.points(p) for p in polys], 255, lineType=cv2.LINE_AA, shift=_SHIFT)
    return out


def _mowing_bands(stain: np.ndarray, right: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Light and dark bands along a mown strip (the mower's passes, a seeded 3-6 m wide)."""
    band_m = rng.uniform(3.0, 6.0)
    bands = (np.floor(right / band_m + rng.uniform(0, 1)) % 2)[None, :]
    return np.clip(0.75 * stain + 0.12 + 0.25 * bands, 0, 1).astype(np.float32)


def _cracks(joints: np.ndarray, grid: _Grid, rwy: RunwayGeometry, rng: np.random.Generator) -> None:
    """Sealed cracks drawn into the joints channel: meandering longitudinal cracks along the paving
    lanes and transverse (thermal) cracks across part of the width, at seeded places."""
    h = rwy.width_m / 2
    s_end = rwy.length_m - rwy.displaced_threshold_m
    lines = []
    n_long = int(rng.integers(2, 5))
    for t in rng.uniform(-0.8 * h, 0.8 * h, n_long):
        s = grid.s0 + rng.uniform(0, 0.4) * (s_end - grid.s0)
        length = rng.uniform(0.2, 0.6) * (s_end - grid.s0)
        steps = max(2, int(length / 6.0))
        along = s + np.linspace(0, length, steps)
        right = np.clip(t + np.cumsum(rng.normal(0, 0.25, steps)), -h + 0.5, h - 0.5)
        lines.append(np.column_stack([along, right]))
    for s in np.sort(rng.uniform(grid.s0, s_end, int((s_end - grid.s0) / rng.uniform(15.0, 40.0)))):
        t0 = rng.uniform(-h, 0.2 * h)
        t1 = min(h, t0 + rng.uniform(0.3, 1.0) * rwy.width_m)
        steps = max(2, int((t1 - t0) / 2.0))
        right = np.linspace(t0, t1, steps)
        along = s + np.cumsum(rng.normal(0, 0.12, steps))
        lines.append(np.column_stack([along, right]))
    value = int(rng.uniform(200, 255))
    # sealant bands ~0.3 m wide: two texels, so they survive the first mip levels
    cv2.polylines(joints, [grid.points(p) for p in lines], False, value, 2, lineType=cv2.LINE_AA, shift=_SHIFT)


_FIELD_PALETTE = np.array(
    [
        [0.20, 0.32, 0.10],
        [0.26, 0.36, 0.12],
        [0.33, 0.38, 0.16],
        [0.45, 0.42, 0.22],
        [0.38, 0.30, 0.18],
        [0.17, 0.27, 0.09],
        [0.52, 0.48, 0.28],
        [0.29, 0.33, 0.15],
    ]
)  # linear-light albedo of grass, crops, stubble, bare soil


def fields_texture(airport: Airport, size: int = 2048) -> np.ndarray:
    """(size, size, 4) uint8: RGB linear albedo, A texel-scale variation (where snow settles).

    Fields are Voronoi cells (OpenCV's Subdiv2D), stretched along a seeded direction so they look
    like fields rather than bubbles, edged with thin hedgerows. Row 0 is at north = -extent/2.
    """
    rng = np.random.default_rng(airport.seed + 7919)
    px_per_m = size / FIELDS_EXTENT_M
    n_fields = 900
    ang = rng.uniform(0, np.pi)
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    stretch = np.diag([1.0, 1.8])
    fwd, back = rot @ stretch, np.linalg.inv(rot @ stretch)
    lim = FIELDS_EXTENT_M * 1.2
    seeds = rng.uniform(-lim, lim, size=(n_fields, 2))
    sub = cv2.Subdiv2D((int(-4 * lim), int(-4 * lim), int(8 * lim), int(8 * lim)))
    for p in seeds @ fwd.T:
        sub.insert((float(p[0]), float(p[1])))
    facets, _ = sub.getVoronoiFacetList([])
    img = np.zeros((size, size, 3), np.float32)
    polys = []
    for facet in facets:
        poly = (np.asarray(facet, np.float64) @ back.T + FIELDS_EXTENT_M / 2) * px_per_m
        polys.append(np.round(poly * 16).astype(np.int32))
        colour = _FIELD_PALETTE[rng.integers(0, len(_FIELD_PALETTE))] * rng.uniform(0.85, 1.15)
        cv2.fillPoly(img, [polys[-1]], colour.tolist(), lineType=cv2.LINE_8, shift=4)
    cv2.polylines(img, polys, True, (0.07, 0.12, 0.05), 1, lineType=cv2.LINE_AA, shift=4)
    # The airfield: mown grass within ~250 m of every runway.
    airfield = np.zeros((size, size), np.uint8)
    for rwy in (airport.runway, *airport.other_runways):
        px = (rwy.paved_corners_enu()[:, :2] + FIELDS_EXTENT_M / 2) * px_per_m
        cv2.fillPoly(airfield, [np.round(px).astype(np.int32)], 255)
    k = int(2 * 260 * px_per_m) + 1
    airfield = cv2.dilate(airfield, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    airfield = cv2.GaussianBlur(airfield.astype(np.float32) / 255.0, (0, 0), 3.0)[..., None]
    img = img * (1 - airfield) + np.array([0.24, 0.36, 0.12], np.float32) * airfield
    fine = tileable_noise(size, 2.0, rng)
    coarse = tileable_noise(size, 40.0, rng)
    img = np.clip(img * (0.75 + 0.35 * fine[..., None] + 0.2 * (coarse[..., None] - 0.5)), 0, 1)
    variation = np.clip(0.6 * fine + 0.4 * coarse, 0, 1)
    return (np.dstack([img, variation]) * 255).astype(np.uint8)
