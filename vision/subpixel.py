"""Sub-pixel sidelines: each chosen line refitted to the grey-level edge it lies on.

Hough's (rho, theta) are quantised (1 px, 0.5 deg) and the binary edge map it votes on is whole
pixels: on a small runway (15-20 px wide at 320x240, the sidelines 30-60 px long) one pixel of
quantisation at each end is 2-4 deg of angle. The edge's position along each row is known far more
finely from the grey levels: the gradient across an antialiased edge is a blurred step whose
centroid is the edge to a tenth of a pixel.

:func:`refit_line` takes every crop pixel within ``band_px`` of the line on the rows where the
runway lies, weighs it by the gradient component across the line (less the band's median, so the
grass texture around the edge weighs nothing) and fits the line by weighted total least squares
(the weighted centroid and the principal axis of the weighted scatter). The band then follows the
new line and the fit is repeated a few times: the first band is centred on the Hough line, which
may be a pixel off the edge, so the first fit is pulled towards the band's middle.

Per row only the outermost step counts (see :func:`_outer_steps`), and the rows are fitted by
weighted least squares with a Tukey reweighting, so the threshold's piano keys (1.5 m inside the
edge) do not tilt the line.

Limit (measured, tests/vision/test_subpixel.py and the report of issue 15): when the runway's
white side stripe (0.9 m) is under about a pixel wide, its two steps (grass to paint, paint to
asphalt) blur into one whose centroid lies inside the pavement edge by a fraction of a pixel that
grows towards the camera; the refit then tilts the line by 1-2 deg, no better than the edge-pixel
fit. That is why ``LinesConfig.subpixel`` is off by default.
"""

from __future__ import annotations

import cv2
import numpy as np

from vision.edges import Crop
from vision.geometry import line_from_points, line_to_frame
from vision.types import Line

__all__ = ["across_gradient", "refit_line"]


def across_gradient(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(gx, gy)`` float32 Sobel gradients of the ``(h, w, 3)`` or ``(h, w)`` crop's grey levels
    (mean of the channels: a green/grey boundary of equal luminance still has a colour step)."""
    g = image.astype(np.float32)
    if g.ndim == 3:
        g = g.mean(axis=2)
    return cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)


def _outer_steps(gn: np.ndarray, u: np.ndarray, ok: np.ndarray, floor: float,
                 outward: float) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``gn`` (``(rows, K)`` gradient across the line at columns ``u``), the weighted
    centroid and weight of the outermost step: scanning from outside in, the first sample above
    ``max(floor, 0.3 * row max)`` and its run of samples of the same sign. A side stripe gives two
    steps of opposite sign (grass to paint, paint to asphalt) under a pixel apart; the runway's edge
    is the outer one, and splitting the steps by sign keeps the inner one out of the centroid."""
    order = slice(None, None, -1) if outward > 0 else slice(None)
    g, uu, okk = gn[:, order], u[:, order], ok[:, order]
    rows = g.shape[0]
    uc = np.zeros(rows)
    wsum = np.zeros(rows)
    mag = np.abs(g) * okk
    for i in range(rows):
        m = mag[i]
        thr = max(floor, 0.3 * float(m.max()))
        if thr <= 0:
            continue
        hit = np.nonzero(m >= thr)[0]
        if hit.size == 0:
            continue
        j0 = j1 = int(hit[0])
        sg = np.sign(g[i, j0])
        while j0 > 0 and okk[i, j0 - 1] and np.sign(g[i, j0 - 1]) == sg and m[j0 - 1] > floor:
            j0 -= 1
        while j1 + 1 < m.size and okk[i, j1 + 1] and np.sign(g[i, j1 + 1]) == sg and m[j1 + 1] > floor:
            j1 += 1
        wt = m[j0:j1 + 1] - floor
        if wt.sum() <= 0:
            continue
        uc[i] = float(np.sum(wt * uu[i, j0:j1 + 1]) / wt.sum())
        wsum[i] = float(wt.sum())
    return uc, wsum


def refit_line(grad: tuple[np.ndarray, np.ndarray], crop: Crop, line: Line, band_px: float,
               v_lo: float, v_hi: float, outward: float, iterations: int = 3, min_points: int = 12,
               reject_px: float = 1.5) -> Line:
    """``line`` (frame px) refitted to the gradient of the crop (``grad`` from :func:`across_gradient`)
    within ``band_px`` (crop px) of it, on crop rows ``v_lo..v_hi``; ``line`` itself when fewer than
    ``min_points`` rows carry weight. ``outward``: +1 if the outside of the runway is towards +u
    (the right sideline), -1 for the left one."""
    gx, gy = grad
    h, w = gx.shape
    lo, hi = max(0, int(np.ceil(v_lo))), min(h - 1, int(np.floor(v_hi)))
    if hi - lo + 1 < min_points:
        return line
    n = line.normal
    c, s = float(n[0]), float(n[1])
    r_crop = (line.r - crop.origin[0] * c - crop.origin[1] * s) * crop.scale
    vs = np.arange(lo, hi + 1, dtype=np.float64)
    # the line as u = a + b v in crop px (sidelines are never horizontal)
    b = -s / c
    a = r_crop / c
    k = int(np.ceil(band_px / max(abs(c), 0.2))) + 1  # the band measured along the row
    offs = np.arange(-k, k + 1, dtype=np.float64)
    for _ in range(max(1, iterations)):
        u = np.round((a + b * vs)[:, None] + offs[None, :])
        ok = (u >= 0) & (u <= w - 1) & (np.abs((u - (a + b * vs)[:, None]) * c) <= band_px)
        ui = np.clip(u, 0, w - 1).astype(np.intp)
        vi = np.broadcast_to(vs[:, None].astype(np.intp), u.shape)
        gn = (gx[vi, ui] * c + gy[vi, ui] * s) * ok
        floor = float(np.median(np.abs(gn[ok]))) if ok.any() else 0.0
        uc, row_w = _outer_steps(gn, u, ok, floor, outward)
        good = row_w > 0
        if int(good.sum()) < min_points:
            return line
        uc = uc[good]
        vv, ww = vs[good], row_w[good]
        # weighted least squares of u = a + b v, then Tukey-reweighted (rows more than ``reject_px``
        # off get no weight) so rows held by paint (the threshold's piano keys start 1.5 m inside
        # the edge) or a taxiway joining the runway do not tilt the line
        rw = np.ones_like(ww)
        for _ in range(6):
            wt = ww * rw
            A = np.stack([np.ones_like(vv), vv], axis=1) * np.sqrt(wt)[:, None]
            sol, *_ = np.linalg.lstsq(A, uc * np.sqrt(wt), rcond=None)
            res = np.abs(uc - sol[0] - sol[1] * vv)
            rw = np.clip(1.0 - (res / reject_px) ** 2, 0.0, None) ** 2
            if int((rw > 0).sum()) < min_points:
                return line
        if abs(np.arctan(sol[1]) - np.arctan(b)) > np.radians(10.0):
            return line  # the band held something else than one edge: keep the measurement we had
        a, b = float(sol[0]), float(sol[1])
    fit = line_from_points(np.array([a + b * lo, float(lo)]), np.array([a + b * hi, float(hi)]))
    return line_to_frame(fit, crop.origin, crop.scale)
