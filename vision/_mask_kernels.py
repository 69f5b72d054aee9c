"""A row-span dilation for :meth:`vision.edges.EdgeDetector._mask`: ``cv2.dilate``'s output, cheaper.

The edge mask is a filled convex polygon grown by a disc (``cv2.MORPH_ELLIPSE``). Every row of
such a mask is one run of set pixels, and every row of the structuring element is one run centred
on its anchor column, so the dilation of row ``y`` is the union over the element's rows ``dy`` of
the input run of row ``y + dy`` widened by that element row's half-width: a few run fills per row
instead of the element's area of max operations per pixel. The caller checks both conditions and
uses ``cv2.dilate`` when either fails, so the result is always ``cv2.dilate``'s (constant border:
pixels outside the image add nothing).
"""

from __future__ import annotations

import numpy as np

from vision._numba import njit


@njit(cache=True, nogil=True, boundscheck=False)
def row_runs(mask, lo, hi):  # pragma: no cover - compiled
    """First and last set column of every row of ``mask`` (``hi < lo`` for an empty row); returns
    False when a row's set pixels are not one run."""
    h, w = mask.shape
    for y in range(h):
        first = -1
        last = -2
        n = 0
        for x in range(w):
            if mask[y, x] != 0:
                if first < 0:
                    first = x
                last = x
                n += 1
        lo[y] = first if first >= 0 else 0
        hi[y] = last if first >= 0 else -1
        if n and n != last - first + 1:
            return False
    return True


@njit(cache=True, nogil=True, boundscheck=False)
def dilate_runs(lo, hi, half, out):  # pragma: no cover - compiled
    """``out`` (zeroed, ``(h, w)`` uint8) = 255 on the union, for each element row ``k`` (offset
    ``k - r``, ``r = (len(half) - 1) // 2``, half-width ``half[k]``, < 0 for an empty element row),
    of the runs ``lo[y + dy] - half[k] .. hi[y + dy] + half[k]`` of the rows ``y + dy``."""
    h, w = out.shape
    r = (half.size - 1) // 2
    s0 = np.empty(half.size, np.int64)
    s1 = np.empty(half.size, np.int64)
    for y in range(h):
        n = 0
        for k in range(half.size):  # this row's runs, kept sorted by start (insertion)
            a = half[k]
            src = y + k - r
            if a < 0 or src < 0 or src >= h or hi[src] < lo[src]:
                continue
            x0 = max(0, lo[src] - a)
            x1 = min(w - 1, hi[src] + a)
            q = n
            while q > 0 and s0[q - 1] > x0:
                s0[q] = s0[q - 1]
                s1[q] = s1[q - 1]
                q -= 1
            s0[q] = x0
            s1[q] = x1
            n += 1
        q = 0
        while q < n:  # fill each maximal union of overlapping or touching runs once
            a0, a1 = s0[q], s1[q]
            q += 1
            while q < n and s0[q] <= a1 + 1:
                a1 = max(a1, s1[q])
                q += 1
            out[y, a0:a1 + 1] = 255
