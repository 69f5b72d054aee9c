"""OpenCV's standard Hough transform (``cv2.HoughLinesWithAccumulator``), same output, ~2x faster.

The lines stage spends about half its time in the Hough accumulator (every edge pixel votes at
every one of the 360 angles of 0.5 degrees). OpenCV's ``HoughLinesStandard`` does that in a
scalar loop, pixel by pixel; :func:`hough_lines_with_accumulator` repeats its arithmetic exactly
(the float32 sine/cosine table built by accumulating the float32 angle step, the float32
``x cos + y sin``, round half to even, the 4-neighbour local-maximum test, the sort by votes then
accumulator index, the float32 ``rho`` and ``theta`` of the output) but loops angle by angle, so
the per-pixel products vectorise. The result is the array OpenCV returns, bit for bit (checked
against ``cv2`` in tests/vision/test_hough.py); without numba, or for the multi-scale variant, it
calls OpenCV.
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
    def _accumulate(xs, ys, tab_cos, tab_sin, numrho, accum):  # pragma: no cover - compiled
        """Stage 1: ``accum[(n + 1) * (numrho + 2) + r + 1] += 1`` for every pixel and angle ``n``,
        ``r = rint(x cos_n + y sin_n) + (numrho - 1) // 2`` in float32 (no FMA: numba keeps the
        multiply and the add apart without fastmath)."""
        off = (numrho - 1) // 2 + 1
        for n in range(tab_cos.size):
            c = tab_cos[n]
            s = tab_sin[n]
            row = (n + 1) * (numrho + 2) + off
            for p in range(xs.size):
                accum[row + np.int64(np.rint(xs[p] * c + ys[p] * s))] += 1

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


def hough_lines_with_accumulator(edges: np.ndarray, rho: float, theta: float, threshold: int) -> np.ndarray | None:
    """``cv2.HoughLinesWithAccumulator(edges, rho, theta, threshold)``: ``(N, 3)`` float32
    ``(rho, theta, votes)`` strongest first (ties by accumulator index); ``(0, 3)`` when no line."""
    if not HAVE_NUMBA or edges.dtype != np.uint8 or edges.ndim != 2:
        return cv2.HoughLinesWithAccumulator(edges, rho, theta, int(threshold))
    h, w = edges.shape
    rho32, theta32 = np.float32(rho), np.float32(theta)
    irho = np.float32(np.float32(1.0) / rho32)
    numangle = _num_angles(float(theta32))
    numrho = int(np.rint(np.float32((w + h) * 2 + 1) / rho32))
    tab_sin, tab_cos = _trig_table(numangle, theta32, irho)
    ys, xs = np.nonzero(edges)
    accum = np.zeros((numangle + 2) * (numrho + 2), np.int32)
    _accumulate(xs.astype(np.float32), ys.astype(np.float32), tab_cos, tab_sin, numrho, accum)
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
