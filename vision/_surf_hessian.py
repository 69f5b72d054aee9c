"""Fast-Hessian detector of SURF (Bay et al. 2008): box-filter responses, scale-space maxima.

Internal module of :mod:`vision.surf`. Everything here works on an integral image of shape
``(H + 1, W + 1)`` (``ii[r, c]`` = sum of ``img[:r, :c]``) held as int32 so box sums are exact
(and half the memory traffic of int64); responses are float32 in grey levels squared, the units
OpenCV's ``hessianThreshold`` refers to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Bay et al.: the relative weight that balances the box approximation of Dxy against Dxx/Dyy.
DXY_WEIGHT_SQ = 0.81
# An int32 integral image is exact while 255 * H * W < 2**31.
_MAX_PIXELS = (2**31 - 1) // 255


def integral_image(gray: np.ndarray) -> np.ndarray:
    """Integral image of a 2-D uint8 image.

    Args:
        gray: ``(H, W)`` uint8 with ``H * W <= 8.4e6`` (so int32 sums cannot overflow).

    Returns:
        ``(H + 1, W + 1)`` int32 with a zero first row and column.
    """
    if gray.size > _MAX_PIXELS:
        raise ValueError(f"image of {gray.shape} is too large for an int32 integral image")
    ii = np.zeros((gray.shape[0] + 1, gray.shape[1] + 1), dtype=np.int32)
    np.cumsum(np.cumsum(gray, axis=0, dtype=np.int32), axis=1, out=ii[1:, 1:])
    return ii


def filter_size(octave: int, layer: int) -> int:
    """Box filter side for ``layer`` (0-based) of ``octave``: ``(9 + 6 * layer) << octave``."""
    return (9 + 6 * layer) << octave


@dataclass(frozen=True)
class BoxFilter:
    """Lobe geometry of one filter size, in pixels from the filter's top-left corner.

    Bay et al.'s layout for an octave-0 size ``s0 = 9 + 6 l`` with lobe length ``l0 = s0 / 3``:
    Dxx has three ``l0``-wide lobes (+1, -2, +1) that are ``2 l0 - 1`` tall and centred; Dyy is
    its transpose; Dxy has four ``l0 x l0`` lobes (+1 -1 / -1 +1) around a one-pixel cross through
    the centre. Octave ``o`` uses the octave-0 filter scaled by ``2**o`` exactly. (For 9 and 15
    this equals OpenCV's rounding of the 9x9 pattern; for 21, 27, 33 OpenCV's rounding gives
    lobes that change shape from layer to layer, which measurably hurt repeatability here.)
    """

    size: int
    lobe: int  # l0 (scaled): Dxx lobes span [0, l0), [l0, 2 l0), [2 l0, 3 l0) along x
    band: tuple[int, int]  # [lo, hi): extent of the Dxx lobes across (along y)
    xy_a: tuple[int, int]  # [a0, a1): first Dxy band (rows and columns)
    xy_b: tuple[int, int]  # [b0, b1): second Dxy band
    w_dd: float  # 1 / area of one Dxx (or Dyy) lobe
    w_xy: float  # 1 / area of one Dxy lobe


def box_filter(size: int) -> BoxFilter:
    """Geometry of the ``size`` filter (``size = (9 + 6 l) << octave``)."""
    octave = (size & -size).bit_length() - 1  # size = odd << octave
    s0, k = size >> octave, 1 << octave
    if s0 < 9 or (s0 - 9) % 6:
        raise ValueError(f"filter size must be (9 + 6 l) << octave, got {size}")
    l0 = s0 // 3
    c = (s0 - 1) // 2  # the centre row/column, left out of the Dxy lobes
    lo, hi = (l0 + 1) // 2, s0 - (l0 + 1) // 2  # 2 l0 - 1 tall, centred
    return BoxFilter(
        size=size,
        lobe=l0 * k,
        band=(lo * k, hi * k),
        xy_a=((c - l0) * k, c * k),
        xy_b=((c + 1) * k, (c + 1 + l0) * k),
        w_dd=1.0 / (l0 * (hi - lo) * k * k),
        w_xy=1.0 / (l0 * l0 * k * k),
    )


@dataclass(frozen=True)
class LayerGrid:
    """Where one filter size is evaluated on an octave's sampling grid.

    Grid index ``i`` (rows) has the filter's top-left row at ``step * (i - margin)`` and its
    centre at ``step * (i - margin) + (size - 1) / 2``; ``margin = (size // 2) // step``. With this
    convention every layer of an octave puts grid index ``i`` at the same image position
    (``step * i + (step - 1) / 2``), which is what 3x3x3 suppression across layers needs.
    """

    size: int
    step: int
    margin: int
    n_rows: int  # number of valid (filter fully inside) positions along rows
    n_cols: int


def layer_grid(size: int, step: int, height: int, width: int) -> LayerGrid:
    """Valid evaluation positions of a ``size`` filter sampled every ``step`` pixels."""
    n_rows = (height - size) // step + 1 if height >= size else 0
    n_cols = (width - size) // step + 1 if width >= size else 0
    return LayerGrid(size, step, (size // 2) // step, n_rows, n_cols)


def hessian_layer(ii: np.ndarray, size: int, step: int) -> tuple[np.ndarray, np.ndarray, LayerGrid]:
    """Box-filter Hessian determinant and trace of one filter size at every valid position.

    Each derivative is built from "strip" sums: e.g. for Dxx, ``R = ii[band_hi] - ii[band_lo]``
    (rows strided by ``step``) holds, for every column c, the sum over the lobe band of columns
    ``< c``; the three lobes are then differences of four column-shifted views of ``R``. That is
    about 20 whole-grid array operations per layer, with no per-pixel Python loop.

    Args:
        ii: ``(H + 1, W + 1)`` int32 integral image.
        size: filter side in pixels (9, 15, ...).
        step: sampling step in pixels.

    Returns:
        ``(det, trace, grid)``: ``det`` and ``trace`` are ``(grid.n_rows, grid.n_cols)`` float32
        at the valid positions only (index ``k`` is grid index ``k + grid.margin``);
        ``det = Dxx * Dyy - 0.81 * Dxy**2`` and ``trace = Dxx + Dyy``.
    """
    grid = layer_grid(size, step, ii.shape[0] - 1, ii.shape[1] - 1)
    nr, nc = grid.n_rows, grid.n_cols
    if nr == 0 or nc == 0:
        empty = np.zeros((nr, nc), dtype=np.float32)
        return empty, empty.copy(), grid
    f = box_filter(size)

    def rows(y: int) -> slice:  # the grid's rows of ii, offset y into the filter
        return slice(y, y + step * (nr - 1) + 1, step)

    def cols(x: int) -> slice:
        return slice(x, x + step * (nc - 1) + 1, step)

    l0, (lo, hi) = f.lobe, f.band
    # Dxx = (E3 - E0) - 3 (E2 - E1): +1/-2/+1 lobes that share their edges E.
    r = ii[rows(hi), :] - ii[rows(lo), :]
    t = r[:, cols(3 * l0)] - r[:, cols(0)]
    t -= 3 * (r[:, cols(2 * l0)] - r[:, cols(l0)])
    dxx = t.astype(np.float32)
    dxx *= f.w_dd
    c = ii[:, cols(hi)] - ii[:, cols(lo)]
    t = c[rows(3 * l0), :] - c[rows(0), :]
    t -= 3 * (c[rows(2 * l0), :] - c[rows(l0), :])
    dyy = t.astype(np.float32)
    dyy *= f.w_dd
    # Dxy = D(cols a) - D(cols b) with D = (band-a rows) - (band-b rows) strip sums.
    (a0, a1), (b0, b1) = f.xy_a, f.xy_b
    d = ii[rows(a1), :] - ii[rows(a0), :]
    d -= ii[rows(b1), :] - ii[rows(b0), :]
    t = d[:, cols(a1)] - d[:, cols(a0)]
    t -= d[:, cols(b1)] - d[:, cols(b0)]
    dxy = t.astype(np.float32)
    dxy *= f.w_xy
    det = dxx * dyy
    dxy *= dxy
    dxy *= DXY_WEIGHT_SQ
    det -= dxy
    dxx += dyy
    return det, dxx, grid


@dataclass(frozen=True)
class Extrema:
    """Interpolated scale-space maxima of one detection run; arrays of shape ``(N,)``."""

    x: np.ndarray
    y: np.ndarray
    size: np.ndarray
    response: np.ndarray
    laplacian: np.ndarray  # int8, sign of the trace
    octave: np.ndarray  # int32


def _octave_stack(
    ii: np.ndarray, octave: int, n_layers: int
) -> tuple[np.ndarray, np.ndarray, list[LayerGrid], int]:
    """Determinants of all ``n_layers + 2`` filter sizes of an octave on one common grid.

    Returns ``(det, trace, grids, step)`` with ``det``/``trace`` float32 of shape
    ``(L + 2, R, C)``; positions where a filter does not fit hold 0.
    """
    height, width = ii.shape[0] - 1, ii.shape[1] - 1
    step = 1 << octave
    n_r, n_c = -(-height // step), -(-width // step)
    det = np.zeros((n_layers + 2, n_r, n_c), dtype=np.float32)
    trace = np.zeros_like(det)
    grids = []
    for layer in range(n_layers + 2):
        d, t, g = hessian_layer(ii, filter_size(octave, layer), step)
        det[layer, g.margin : g.margin + g.n_rows, g.margin : g.margin + g.n_cols] = d
        trace[layer, g.margin : g.margin + g.n_rows, g.margin : g.margin + g.n_cols] = t
        grids.append(g)
    return det, trace, grids, step


# The 26 neighbour offsets of a 3x3x3 cube, (dl, dr, dc).
_CUBE = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])
_CUBE = _CUBE[np.any(_CUBE != 0, axis=1)]


def _maxima(det: np.ndarray, grids: list[LayerGrid], threshold: float) -> np.ndarray:
    """Grid indices ``(M, 3)`` (layer, row, col) of strict 3x3x3 maxima above ``threshold``.

    Only middle layers are searched, and only where the next larger filter fits one sample
    beyond the neighbourhood, so every one of the 26 neighbours is a real response.
    """
    found = []
    for layer in range(1, det.shape[0] - 1):
        g = grids[layer + 1]
        r0, r1 = g.margin + 1, g.margin + g.n_rows - 1
        c0, c1 = g.margin + 1, g.margin + g.n_cols - 1
        if r1 <= r0 or c1 <= c0:
            continue
        centre = det[layer, r0:r1, c0:c1]
        cand = centre > threshold
        # Cheap in-layer pre-filter with shifted views before the full 26-neighbour gather.
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            cand &= centre > det[layer, r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        rr, cc = np.nonzero(cand)
        if rr.size == 0:
            continue
        rr, cc = rr + r0, cc + c0
        val = det[layer, rr, cc]
        nb = det[layer + _CUBE[:, 0:1], rr + _CUBE[:, 1:2], cc + _CUBE[:, 2:3]]
        keep = np.all(val > nb, axis=0)
        found.append(np.stack([np.full(int(keep.sum()), layer), rr[keep], cc[keep]], axis=1))
    if not found:
        return np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(found)


def _interpolate(det: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One Newton step of a 3-D quadratic fit around each maximum.

    Args:
        det: ``(L + 2, R, C)`` octave stack.
        idx: ``(M, 3)`` (layer, row, col) maxima.

    Returns:
        ``(offset, ok)``: ``offset`` ``(M, 3)`` in (col, row, layer) grid units, ``ok`` ``(M,)``
        False where the system is singular or any ``|offset| > 1`` (the maximum is not here).
    """
    lay, r, c = idx[:, 0], idx[:, 1], idx[:, 2]

    def v(dl: int, dr: int, dc: int) -> np.ndarray:
        return det[lay + dl, r + dr, c + dc].astype(np.float64)  # solve in double precision

    v0 = v(0, 0, 0)
    gx = (v(0, 0, 1) - v(0, 0, -1)) / 2
    gy = (v(0, 1, 0) - v(0, -1, 0)) / 2
    gs = (v(1, 0, 0) - v(-1, 0, 0)) / 2
    grad = np.stack([gx, gy, gs], axis=1)
    dxx = v(0, 0, 1) + v(0, 0, -1) - 2 * v0
    dyy = v(0, 1, 0) + v(0, -1, 0) - 2 * v0
    dss = v(1, 0, 0) + v(-1, 0, 0) - 2 * v0
    dxy = (v(0, 1, 1) - v(0, 1, -1) - v(0, -1, 1) + v(0, -1, -1)) / 4
    dxs = (v(1, 0, 1) - v(1, 0, -1) - v(-1, 0, 1) + v(-1, 0, -1)) / 4
    dys = (v(1, 1, 0) - v(1, -1, 0) - v(-1, 1, 0) + v(-1, -1, 0)) / 4
    hess = np.stack([dxx, dxy, dxs, dxy, dyy, dys, dxs, dys, dss], axis=1).reshape(-1, 3, 3)
    det_h = np.linalg.det(hess) if len(idx) else np.zeros(0)
    ok = np.abs(det_h) > 1e-12
    offset = np.zeros((len(idx), 3))
    if ok.any():
        offset[ok] = -np.linalg.solve(hess[ok], grad[ok][:, :, None])[:, :, 0]
    ok &= np.all(np.abs(offset) <= 1.0, axis=1)
    return offset, ok


def fast_hessian(ii: np.ndarray, threshold: float, n_octaves: int, n_layers: int) -> Extrema:
    """Detect interpolated scale-space maxima of the box-filter Hessian determinant.

    Args:
        ii: ``(H + 1, W + 1)`` int32 integral image.
        threshold: minimum determinant (grey levels squared), OpenCV's ``hessianThreshold``.
        n_octaves: number of octaves; octave ``o`` samples every ``2**o`` pixels.
        n_layers: maxima layers per octave (``n_layers + 2`` filters are evaluated).

    Returns:
        :class:`Extrema` in image pixel coordinates (pixel centres at integers), unsorted.
    """
    parts: list[tuple[np.ndarray, ...]] = []
    for octave in range(n_octaves):
        det, trace, grids, step = _octave_stack(ii, octave, n_layers)
        idx = _maxima(det, grids, threshold)
        if len(idx) == 0:
            continue
        offset, ok = _interpolate(det, idx)
        idx, offset = idx[ok], offset[ok]
        lay, r, c = idx[:, 0], idx[:, 1], idx[:, 2]
        sizes = np.array([g.size for g in grids], dtype=np.float64)
        # Centre of grid index i is step * i + (step - 1) / 2 for every layer (see LayerGrid).
        centre_c = step * c + (step - 1) / 2.0
        centre_r = step * r + (step - 1) / 2.0
        size_step = float(sizes[1] - sizes[0])  # 6 << octave between adjacent layers
        parts.append(
            (
                centre_c + offset[:, 0] * step,
                centre_r + offset[:, 1] * step,
                sizes[lay] + offset[:, 2] * size_step,
                det[lay, r, c],
                np.sign(trace[lay, r, c]).astype(np.int8),
                np.full(len(idx), octave, dtype=np.int32),
            )
        )
    if not parts:
        z = np.zeros(0)
        return Extrema(z, z, z, z, np.zeros(0, np.int8), np.zeros(0, np.int32))
    cols = [np.concatenate(p) for p in zip(*parts, strict=True)]
    return Extrema(*cols)
