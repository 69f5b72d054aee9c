"""OpenCV's standard Hough transform (``cv2.HoughLinesWithAccumulator``), same output, several times faster.

The lines stage spends about half its time in the Hough accumulator (every edge pixel votes at
every one of the 360 angles of 0.5 degrees). OpenCV's ``HoughLinesStandard`` does that in a
scalar loop, pixel by pixel; :func:`hough_lines_with_accumulator` repeats its arithmetic exactly
(the float32 sine/cosine table built by accumulating the float32 angle step, the float32
``x cos + y sin``, round half to even, the 4-neighbour local-maximum test, the sort by votes then
accumulator index, the float32 ``rho`` and ``theta`` of the output) but loops angle by angle, so
the per-pixel products vectorise, and counts into interleaved histograms (see ``_accumulate``):
~1 ms against OpenCV's ~2.2 ms for a 160x170 RoI edge map of ~1,000 pixels on one core. The
result is the array OpenCV returns, bit for bit, at ``rho = 1`` (checked against ``cv2`` in
tests/vision/test_hough.py; at other ``rho`` the arrays differed before the histograms too);
without numba, or for the multi-scale variant, it calls OpenCV.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the environment
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "hough_lines_with_accumulator", "warm_up"]

_OPTS = {"cache": True, "nogil": True, "boundscheck": False, "error_model": "numpy"}


def _num_angles(theta: float) -> int:
    """OpenCV's ``computeNumangle`` for ``[0, pi)``: the last angle dropped when it is ~pi."""
    n = math.floor(math.pi / theta) + 1
    if n > 1 and abs(math.pi - (n - 1) * theta) < theta / 2:
        n -= 1
    return n


@functools.lru_cache(maxsize=8)
def _trig_table(numangle: int, theta32: np.float32, irho: np.float32) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's ``createTrigTable``: the float32 angle accumulated step by step, ``sin``/``cos``
    in double times ``irho``, rounded to float32 (made once per resolution)."""
    tab_sin = np.empty(numangle, np.float32)
    tab_cos = np.empty(numangle, np.float32)
    ang = np.float32(0.0)
    for n in range(numangle):
        tab_sin[n] = np.float32(math.sin(float(ang)) * float(irho))
        tab_cos[n] = np.float32(math.cos(float(ang)) * float(irho))
        ang = np.float32(ang + theta32)
    return tab_sin, tab_cos


if HAVE_NUMBA:

    @njit(**_OPTS)
    def _accumulate(xs, ys, tab_cos, tab_sin, numrho, accum, width, height):  # pragma: no cover - compiled
        """Stage 1: ``accum[(n + 1) * (numrho + 2) + r + 1] += 1`` for every pixel and angle ``n``,
        ``r = rint(x cos_n + y sin_n) + (numrho - 1) // 2`` in float32 (no FMA: numba keeps the
        multiply and the add apart without fastmath).

        Per angle, the bins of all pixels are computed first (a loop that vectorises), then counted
        into four interleaved histograms, summed into the accumulator row over the bins the
        ``width`` x ``height`` map can reach: consecutive pixels of an edge often fall into the same
        bin, and one histogram makes each increment wait for the previous one's store. The counts,
        hence the accumulator, are the same as one pixel after another (~3x faster on one core)."""
        off = (numrho - 1) // 2 + 1
        st = numrho + 2
        m = xs.size
        m4 = m - m % 4
        bins = np.empty(m, np.int64)
        loc = np.zeros((4, st), np.int32)
        for n in range(tab_cos.size):
            c = tab_cos[n]
            s = tab_sin[n]
            for p in range(m):
                bins[p] = np.int64(np.rint(xs[p] * c + ys[p] * s)) + off
            for p in range(0, m4, 4):
                loc[0, bins[p]] += 1
                loc[1, bins[p + 1]] += 1
                loc[2, bins[p + 2]] += 1
                loc[3, bins[p + 3]] += 1
            for p in range(m4, m):
                loc[0, bins[p]] += 1
            # x cos + y sin is linear: its extremes over the map are at the corners (2 bins of slack
            # for the float32 rounding)
            c64, s64 = np.float64(c), np.float64(s)
            a = min(0.0, (width - 1) * c64) + min(0.0, (height - 1) * s64)
            b = max(0.0, (width - 1) * c64) + max(0.0, (height - 1) * s64)
            lo = max(0, np.int64(np.floor(a)) + off - 2)
            hi = min(st, np.int64(np.ceil(b)) + off + 3)
            row = (n + 1) * st
            for r in range(lo, hi):
                accum[row + r] += loc[0, r] + loc[1, r] + loc[2, r] + loc[3, r]
                loc[0, r] = 0
                loc[1, r] = 0
                loc[2, r] = 0
                loc[3, r] = 0

    @njit(**_OPTS)
    def _local_maxima(accum, numrho, numangle, threshold, out):  # pragma: no cover - compiled
        """Stage 2, OpenCV's ``findLocalMaximums``: indices of the cells above ``threshold`` and
        greater than their left/upper neighbours, not less than their right/lower ones. Scanned row
        by row (OpenCV goes column by column; the caller sorts the indices, so the order is moot)."""
        k = 0
        st = numrho + 2
        for n in range(numangle):
            row = (n + 1) * st + 1
            top = 0
            for r in range(numrho):  # a vectorised pass first: most angles have no cell above threshold
                top = max(top, accum[row + r])
            if top <= threshold:
                continue
            for r in range(numrho):
                b = row + r
                v = accum[b]
                if v > threshold and v > accum[b - 1] and v >= accum[b + 1] and v > accum[b - st] \
                        and v >= accum[b + st]:
                    out[k] = b
                    k += 1
        return k


def hough_lines_with_accumulator(edges: np.ndarray, rho: float, theta: float, threshold: int,
                                 pixels: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray | None:
    """``cv2.HoughLinesWithAccumulator(edges, rho, theta, threshold)``: ``(N, 3)`` float32
    ``(rho, theta, votes)`` strongest first (ties by accumulator index); ``(0, 3)`` when no line.
    ``pixels``: ``np.nonzero(edges)`` when the caller has it."""
    if not HAVE_NUMBA or edges.dtype != np.uint8 or edges.ndim != 2:
        return cv2.HoughLinesWithAccumulator(edges, rho, theta, int(threshold))
    h, w = edges.shape
    rho32, theta32 = np.float32(rho), np.float32(theta)
    irho = np.float32(np.float32(1.0) / rho32)
    numangle = _num_angles(float(theta32))
    numrho = int(np.rint(np.float32((w + h) * 2 + 1) / rho32))
    tab_sin, tab_cos = _trig_table(numangle, theta32, irho)
    ys, xs = np.nonzero(edges) if pixels is None else pixels
    accum = np.zeros((numangle + 2) * (numrho + 2), np.int32)
    _accumulate(xs.astype(np.float32), ys.astype(np.float32), tab_cos, tab_sin, numrho, accum, w, h)
    idx = np.empty(numangle * numrho, np.int64)
    k = _local_maxima(accum, numrho, numangle, int(threshold), idx)
    if k == 0:
        return np.empty((0, 3), np.float32)  # what OpenCV 5 returns (not None)
    idx = np.sort(idx[:k])  # by index, then (stable) by votes descending: OpenCV's hough_cmp_gt
    votes = accum[idx]
    idx = idx[np.argsort(-votes, kind="stable")]
    n = idx // (numrho + 2) - 1
    r = idx - (n + 1) * (numrho + 2) - 1
    out = np.empty((k, 3), np.float32)
    out[:, 0] = (r.astype(np.float32) - np.float32(numrho - 1) * np.float32(0.5)) * rho32
    out[:, 1] = np.float32(0.0) + n.astype(np.float32) * theta32
    out[:, 2] = accum[idx].astype(np.float32)
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now, so that the first frame does not pay."""
    e = np.zeros((8, 8), np.uint8)
    e[2:6, 4] = 255
    hough_lines_with_accumulator(e, 1.0, math.radians(0.5), 1)
