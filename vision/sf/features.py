"""Structured Forests feature channels, bit-compatible with OpenCV's ``RFFeatureGetter``.

The trainer must see exactly the features that ``cv2.ximgproc`` computes at inference time,
otherwise thresholds learnt here land on the wrong side at run time. So every step below
mirrors OpenCV 5.1's ``structured_edge_detection.cpp`` operation by operation in float32
(same resize interpolation choice, same Sobel, the same polynomial ``fastAtan2``, the same
accumulation order in the orientation histogram). Geometry conventions:

- images are ``(H, W, 3)`` float32 RGB in [0, 1];
- channel stacks are ``(h, w, 13)`` float32 at the shrunk resolution ``h = round(H / shrink)``;
- feature ids follow OpenCV's layout (see :func:`feature_lookup`).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
from dataclasses import dataclass

import cv2
import numpy as np

N_CHANNELS = 13
PATCH = 32
INNER = 16
SHRINK = 2
GRID = 5
W_SHRUNK = PATCH // SHRINK  # 16: side of a patch in the shrunk channel image
N_REG = W_SHRUNK * W_SHRUNK * N_CHANNELS  # 3328 regular features
N_PAIRS = GRID * GRID * (GRID * GRID - 1) // 2  # 300 self-similarity pairs per channel
N_SS = N_PAIRS * N_CHANNELS  # 3900
N_FEATURES = N_REG + N_SS  # 7228

_F32 = np.float32


def _round_half_even(x: float) -> int:
    """cvRound: round to nearest, ties to even (what lrint does on x86)."""
    return int(np.rint(x))


def shrunk_size(height: int, width: int, shrink: int = SHRINK) -> tuple[int, int]:
    """Size ``(h, w)`` of the channel image OpenCV computes for an ``(height, width)`` input."""
    return _round_half_even(height / shrink), _round_half_even(width / shrink)


@functools.lru_cache(maxsize=16)
def triangle_kernel(radius: int) -> np.ndarray:
    """1-D triangle kernel of OpenCV's ``imsmooth``: ``(2r+1,)`` float32, sums to 1 (made once per
    radius, read-only: the per-frame filters share it)."""
    if radius <= 1:
        p = _F32(12.0) / _F32(radius) / _F32(radius + 2) - _F32(2.0)
        k = np.array([1 / (p + 2), p / (p + 2), 1 / (p + 2)], dtype=_F32)
    else:
        nrml = _F32((radius + 1.0) ** 2)
        half = np.arange(1, radius + 2, dtype=_F32) / nrml
        k = np.concatenate([half, half[-2::-1]]).astype(_F32)
    k.setflags(write=False)
    return k


def triangle_smooth(img: np.ndarray, radius: int) -> np.ndarray:
    """Separable triangle filter, BORDER_REFLECT_101 (OpenCV's default). Any ``(H, W[, C])``."""
    if radius == 0:
        return img
    k = triangle_kernel(radius)
    out = cv2.sepFilter2D(img, -1, k, k)
    return out.reshape(img.shape)


def _imresize(img: np.ndarray, height: int, width: int) -> np.ndarray:
    """OpenCV's helper: INTER_AREA only when shrinking in both directions, else bilinear."""
    h, w = img.shape[:2]
    interp = cv2.INTER_AREA if (width < w and height < h) else cv2.INTER_LINEAR
    out = cv2.resize(img, (width, height), interpolation=interp)
    return out.reshape((height, width) + img.shape[2:])


def _cube_roots(ys: np.ndarray) -> np.ndarray:
    """``powf(y, 1/3)`` from the C library OpenCV itself calls: numpy's float32 power differs
    in 169 of the 1024 table entries and float64-then-round still in one (index 927)."""
    third = float(_F32(1.0) / _F32(3.0))
    name = ctypes.util.find_library("m")
    if name:
        libm = ctypes.CDLL(name)
        powf = libm.powf
        powf.restype, powf.argtypes = ctypes.c_float, [ctypes.c_float, ctypes.c_float]
        return np.array([powf(float(y), third) for y in ys], dtype=_F32)
    return np.power(ys.astype(np.float64), third).astype(_F32)  # pragma: no cover


@functools.cache
def _luv_table() -> np.ndarray:
    """OpenCV's y -> L lookup table (1024 entries + 40 of padding), float32."""
    a = _F32(29.0**3 / 27)
    y0 = _F32(8.0) / a
    maxi = _F32(1.0) / _F32(270)
    ys = np.arange(1024, dtype=_F32) / _F32(1024)
    table = np.where(ys > y0, _F32(116) * _cube_roots(ys) - _F32(16), ys * a) * maxi
    table = np.concatenate([table, np.full(40, table[-1], dtype=_F32)]).astype(_F32)
    table.setflags(write=False)
    return table


def rgb2luv(rgb: np.ndarray) -> np.ndarray:
    """Dollár-style LUV: ``(H, W, 3)`` float32 RGB in [0, 1] -> ``(H, W, 3)`` float32 ~[0, 1]."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    # Same float32 operation order as the C++ loop, so the lookup index floor(1024*y) agrees.
    x = _F32(0.430574) * r + _F32(0.341550) * g + _F32(0.178325) * b
    y = _F32(0.222015) * r + _F32(0.706655) * g + _F32(0.071330) * b
    z = _F32(0.020183) * r + _F32(0.129553) * g + _F32(0.939180) * b
    denom = (x + _F32(15) * y + _F32(3) * z).astype(np.float64) + 1e-35
    nz = _F32(1.0) / denom.astype(_F32)
    table = _luv_table()
    idx = np.floor(_F32(1024) * y).astype(np.int64)
    lum = table[np.clip(idx, 0, table.size - 1)]
    maxi = _F32(1.0) / _F32(270)
    minu = _F32(-88) * maxi
    minv = _F32(-134) * maxi
    u = lum * (_F32(52) * x * nz - _F32(13) * _F32(0.197833)) - minu
    v = lum * (_F32(117) * y * nz - _F32(13) * _F32(0.468331)) - minv
    return np.stack([lum, u, v], axis=-1).astype(_F32)


_K = _F32(180 / np.pi)
_P1 = _F32(0.9997878412794807) * _K
_P3 = _F32(-0.3258083974640975) * _K
_P5 = _F32(0.1555786518463281) * _K
_P7 = _F32(-0.04432655554792128) * _K
_EPS = _F32(np.finfo(np.float64).eps)


def fast_atan2_deg(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """OpenCV's scalar ``fastAtan2`` in degrees [0, 360), float32, elementwise (same shapes)."""
    ax, ay = np.abs(x), np.abs(y)
    steep = ax < ay
    c = np.where(steep, ax / (ay + _EPS), ay / (ax + _EPS)).astype(_F32)
    c2 = c * c
    a = (((_P7 * c2 + _P5) * c2 + _P3) * c2 + _P1) * c
    a = np.where(steep, _F32(90) - a, a)
    a = np.where(x < 0, _F32(180) - a, a)
    a = np.where(y < 0, _F32(360) - a, a)
    return a.astype(_F32)


def gradient_hist(
    luv: np.ndarray, n_bins: int, cell: int, norm_radius: int
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised gradient magnitude and hard-binned orientation histogram.

    ``luv``: ``(H, W, 3)`` float32. Returns ``mag`` ``(H, W)`` and ``hist``
    ``(ceil(H/cell), ceil(W/cell), n_bins)``, both float32.
    """
    h, w = luv.shape[:2]
    dx = cv2.Sobel(luv, cv2.CV_32F, 1, 0, ksize=1, borderType=cv2.BORDER_REFLECT)
    dy = cv2.Sobel(luv, cv2.CV_32F, 0, 1, ksize=1, borderType=cv2.BORDER_REFLECT)
    m2 = dx * dx + dy * dy
    # Strictly-greater scan over channels: the first channel wins ties, as in the C++ loop.
    best = np.zeros((h, w), dtype=np.int64)
    bestv = m2[..., 0].copy()
    for c in range(1, luv.shape[2]):
        better = m2[..., c] > bestv
        best[better] = c
        bestv[better] = m2[..., c][better]
    gx = np.take_along_axis(dx, best[..., None], axis=2)[..., 0]
    gy = np.take_along_axis(dy, best[..., None], axis=2)[..., 0]
    mag = np.sqrt(np.maximum(bestv, _F32(-1e-5))).astype(_F32)
    ang = fast_atan2_deg(gy, gx) / _F32(180) - (gy < 0).astype(_F32)
    ang = np.where(np.abs(gx) + np.abs(gy) < _F32(1e-5), _F32(0.5), ang).astype(_F32)
    mag = (mag / (triangle_smooth(mag, norm_radius) + _F32(0.01))).astype(_F32)

    bins = np.rint(ang * _F32(n_bins)).astype(np.int64)
    bins[bins >= n_bins] = 0
    hh, hw = -(-h // cell), -(-w // cell)
    contrib = mag / _F32(cell * cell)
    pad = np.zeros((hh * cell, hw * cell), dtype=_F32)
    hist = np.zeros((hh, hw, n_bins), dtype=_F32)
    for b in range(n_bins):
        pad[:h, :w] = np.where(bins == b, contrib, _F32(0))
        acc = hist[..., b]
        # Row-major accumulation order inside each cell, like the C++ loop.
        for dr in range(cell):
            for dc in range(cell):
                acc += pad[dr::cell, dc::cell]
    return mag, hist


def compute_channels(
    padded: np.ndarray,
    shrink: int = SHRINK,
    n_orients: int = 4,
    grad_smooth_radius: int = 0,
    grad_norm_radius: int = 4,
) -> np.ndarray:
    """The 13 channels of ``getFeatures`` for an already padded image.

    ``padded``: ``(H, W, 3)`` float32 RGB in [0, 1]. Returns ``(round(H/shrink), round(W/shrink),
    13)`` float32: L, U, V, M_1, H_1[0..3], M_0.5, H_0.5[0..3].
    """
    if padded.dtype != _F32 or padded.ndim != 3 or padded.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) float32 RGB, got {padded.shape} {padded.dtype}")
    h, w = padded.shape[:2]
    sh, sw = shrunk_size(h, w, shrink)
    luv = rgb2luv(padded)
    chans = [_imresize(luv, sh, sw)]
    for scale in (1.0, 0.5):
        cell = max(1, int(shrink * scale))
        ls = _imresize(luv, _round_half_even(h * scale), _round_half_even(w * scale))
        mag, hist = gradient_hist(triangle_smooth(ls, grad_smooth_radius), n_orients, cell,
                                  grad_norm_radius)
        chans.append(_imresize(mag, sh, sw)[..., None])
        chans.append(_imresize(hist, sh, sw))
    return np.concatenate(chans, axis=2).astype(_F32)


def pad_image(img: np.ndarray, patch: int = PATCH, inner: int = INNER) -> np.ndarray:
    """Reflect-pad by ``(patch - inner) / 2`` on every side, as ``detectEdges`` does."""
    p = (patch - inner) // 2
    return cv2.copyMakeBorder(img, p, p, p, p, cv2.BORDER_REFLECT)


def image_channels(img: np.ndarray) -> np.ndarray:
    """Pad and compute channels: ``(H, W, 3)`` float32 RGB -> ``(h, w, 13)`` float32."""
    return compute_channels(pad_image(img))


def smooth_channels(
    chans: np.ndarray, reg_radius: int = 2, ss_radius: int = 8, shrink: int = SHRINK
) -> tuple[np.ndarray, np.ndarray]:
    """Regular and self-similarity channel images (radii in full-resolution pixels, as in the
    model options; OpenCV divides them by ``shrink`` and rounds). Both ``(h, w, 13)``."""
    reg = triangle_smooth(chans, _round_half_even(reg_radius / shrink))
    ss = triangle_smooth(chans, _round_half_even(ss_radius / shrink))
    return np.ascontiguousarray(reg), np.ascontiguousarray(ss)


def grid_positions(width: int = W_SHRUNK, grid: int = GRID) -> np.ndarray:
    """Self-similarity cell centres inside the shrunk patch: ``(grid,)`` int, [1, 4, 8, 11, 14]."""
    hc = _round_half_even(width / (2.0 * grid))
    return np.array(
        [int((i + 1) * (width + 2 * hc - 1) / (grid + 1.0) - hc + 0.5) for i in range(grid)]
    )


@dataclass(frozen=True)
class FeatureLookup:
    """Per-feature-id offsets into the shrunk patch (all ``(N_FEATURES,)`` int64).

    Regular id: value ``reg[r0 + row_a, c0 + col_a, ch]``. Self-similarity id:
    ``ss[r0 + row_a, c0 + col_a, ch] - ss[r0 + row_b, c0 + col_b, ch]``. ``is_ss`` marks which.
    """

    ch: np.ndarray
    row_a: np.ndarray
    col_a: np.ndarray
    row_b: np.ndarray
    col_b: np.ndarray
    is_ss: np.ndarray


def feature_lookup() -> FeatureLookup:
    """Build the id -> (channel, offsets) table of OpenCV's ``predictEdges``."""
    ids = np.arange(N_REG)
    ch_r = ids // (W_SHRUNK * W_SHRUNK)
    col_r = (ids % (W_SHRUNK * W_SHRUNK)) // W_SHRUNK
    row_r = ids % W_SHRUNK
    pos = grid_positions()
    cells = GRID * GRID
    a_list, b_list, c_list = [], [], []
    # n counts channel first, then pairs a < b in order (the C++ double loop).
    for ch in range(N_CHANNELS):
        for a in range(cells):
            for b in range(a + 1, cells):
                a_list.append(a)
                b_list.append(b)
                c_list.append(ch)
    a_arr, b_arr = np.array(a_list), np.array(b_list)
    return FeatureLookup(
        ch=np.concatenate([ch_r, np.array(c_list)]),
        row_a=np.concatenate([row_r, pos[a_arr % GRID]]),
        col_a=np.concatenate([col_r, pos[a_arr // GRID]]),
        row_b=np.concatenate([row_r, pos[b_arr % GRID]]),
        col_b=np.concatenate([col_r, pos[b_arr // GRID]]),
        is_ss=np.arange(N_FEATURES) >= N_REG,
    )


def patch_features(
    reg: np.ndarray,
    ss: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    feature_ids: np.ndarray | None = None,
) -> np.ndarray:
    """Features of the patches whose top-left corners in the shrunk channel image are
    ``(rows[i], cols[i])``.

    ``reg``, ``ss``: ``(h, w, 13)`` from :func:`smooth_channels`; ``rows``, ``cols``: ``(N,)``
    int with ``rows + 16 <= h``. ``feature_ids``: ``(F,)`` subset (default all 7228).
    Returns ``(N, F)`` float32, column j is feature ``feature_ids[j]``.
    """
    lut = feature_lookup()
    ids = np.arange(N_FEATURES) if feature_ids is None else np.asarray(feature_ids)
    rows = np.asarray(rows)[:, None]
    cols = np.asarray(cols)[:, None]
    out = np.empty((rows.shape[0], ids.size), dtype=_F32)
    sel_reg = ~lut.is_ss[ids]
    ir, iss = ids[sel_reg], ids[~sel_reg]
    if ir.size:
        out[:, sel_reg] = reg[rows + lut.row_a[ir], cols + lut.col_a[ir], lut.ch[ir]]
    if iss.size:
        a = ss[rows + lut.row_a[iss], cols + lut.col_a[iss], lut.ch[iss]]
        b = ss[rows + lut.row_b[iss], cols + lut.col_b[iss], lut.ch[iss]]
        out[:, ~sel_reg] = a - b
    return out
