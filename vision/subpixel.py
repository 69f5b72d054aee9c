"""Sub-pixel sidelines: each chosen line refitted to the grey-level edge it lies on.

Hough's (rho, theta) are quantised (1 px, 0.5 deg) and the binary edge map it votes on is whole
pixels: on a small runway (15-20 px wide at 320x240, the sidelines 30-60 px long) one pixel of
quantisation at each end is 2-4 deg of angle. The edge's position along each row is known far more
finely from the grey levels: the gradient across an antialiased edge is a blurred step whose
centroid is the edge to a tenth of a pixel.

:func:`refit_line` samples the gradient component across the line on every crop row where the
runway lies, within ``band_px`` of the line, and splits each row into *lobes*: runs of samples of
one sign above the band's noise floor; a lobe is significant when its peak is a quarter of the
row's largest. A plain edge (runway to grass) is one lobe. A painted side stripe makes the edge a
bright band with two lobes of opposite sign (surroundings to paint, paint to asphalt), which at
these sizes are under a pixel apart and partly cancel: on some rows only one of them is
significant. What matters for the angle is that every row measures the same thing, so the rule is
chosen once per line:

* an *unresolved stripe* (more than ``TWO_LOBE_FRAC`` of the rows hold a significant lobe of each
  sign, their centroids under ``RESOLVED_PX`` apart): each row gives the centroid of its outermost
  lobe of each sign together, the band's middle;
* else *one step* (or a stripe wide enough to be two edges): its sign, which depends on the scene
  (grass darker or brighter than the runway), is voted once per line, the sign of the outermost
  significant lobe in most rows, and each row gives the centroid of its outermost lobe of that
  sign (the outer boundary: a stripe's inner step or a marking inside the edge does not count).

The centroids are fitted by weighted least squares with a Tukey reweighting (rows more than
``reject_px`` off get no weight) whose weights start from the residuals to the given line, so
the threshold's piano keys, a blast pad, a taxiway joining the runway or a row where the wrong
lobe won do not tilt the line. The band then follows the new line and the fit is repeated.

The refit is a measurement of the same edge, so it is refused (the line given is returned) when it
is not one: fewer than ``min_points`` rows, or under half the sampled rows, support it, or it moves
the line more than ``max_move_px`` (frame px, half a pixel by default: the quantisation it corrects)
at either end of the rows.

Limit (measured, bench/bench_subpixel.py): a side stripe narrower than the blur cannot be told
from its edge by the grey levels alone (the stripe's brightness times its width shifts every
moment of the profile as a shift of the edge would), so any local estimate of the outer edge sits
inside it by a fraction of the stripe's width in pixels, which grows towards the camera. The line
found is then close to a ground line parallel to the edge, and each sideline's angle is off by up
to 2 deg at 15-20 px. On the bench's small runways the refit is better on average than the
edge-pixel fit (sideline error: plain synthetic strips 0.31 vs 0.62 deg, side-striped 1.66 vs 1.84,
rendered scenes 2.61 vs 3.07) but not in every case: 2 of 7 plain strips, 1 of 7 striped ones and
5 of 21 rendered scenes come out worse, by up to 1 deg. That is why ``LinesConfig.subpixel`` stays
off by default.
"""

from __future__ import annotations

import cv2
import numpy as np

from vision.edges import Crop
from vision.geometry import line_from_points, line_to_frame
from vision.types import Line

__all__ = ["across_gradient", "refit_line"]

SIGNIFICANT_FRAC = 0.25  # a lobe counts when its peak is this fraction of the row's largest |gradient|
# a line is a two-lobe band (a side stripe) when more than this fraction of its rows hold a
# significant lobe of each sign (measured: 0.03-0.27 on plain synthetic edges, 0.12-0.78 striped)
TWO_LOBE_FRAC = 0.15
RESOLVED_PX = 1.5  # frame px: a two-lobe band's lobes further apart are two edges, the outer one counts
SUPPORT_FRAC = 0.5  # of the sampled rows: the refit is refused when fewer rows support it
CONVERGED_PX = 0.01  # crop px: the reweighted fit stops when its ends move less


def across_gradient(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(gx, gy)`` float32 Sobel gradients of the ``(h, w, 3)`` or ``(h, w)`` crop's grey levels
    (mean of the channels: a green/grey boundary of equal luminance still has a colour step)."""
    g = image.astype(np.float32)
    if g.ndim == 3:
        g = g.mean(axis=2)
    return cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)


def _outermost_lobe(g: np.ndarray, floor: float, thr: np.ndarray, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``g`` (``(rows, K)``, column 0 outermost), the index of the first sample of sign
    ``sign`` reaching ``thr`` (the row's threshold) and the mask of the lobe (the run of samples
    of that sign above ``floor``) holding it; rows without one have index K and an empty mask."""
    rows, k = g.shape
    same = (g * sign) > floor
    hit = same & (np.abs(g) >= thr[:, None])
    any_hit = hit.any(axis=1)
    first = np.where(any_hit, np.argmax(hit, axis=1), k)
    # runs of ``same``: a sample's run id is the number of breaks before it in its row
    run = np.cumsum(~same, axis=1)
    idx = np.minimum(first, k - 1)
    mask = same & (run == run[np.arange(rows), idx][:, None]) & any_hit[:, None]
    return first, mask


def _centroids(wt: np.ndarray, uu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the ``wt``-weighted mean of ``uu`` (0 where the row has no weight) and the weight."""
    wsum = wt.sum(axis=1)
    return np.divide((wt * uu).sum(axis=1), wsum, out=np.zeros_like(wsum), where=wsum > 0), wsum


def _row_edges(gn: np.ndarray, u: np.ndarray, ok: np.ndarray, outward: float,
               resolved_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the centroid (crop u) and weight of the line's edge (weight 0: none in the row).
    ``gn``, ``u``, ``ok``: ``(rows, K)`` gradient across the line, the sample columns and the in-band
    mask, columns in increasing u; ``resolved_px``: the lobes of a two-lobe band further apart than
    this (crop px, median over the rows) are two edges. The same rule holds on every row (see the
    module's docstring)."""
    order = slice(None, None, -1) if outward > 0 else slice(None)
    g = np.where(ok, gn, 0.0)[:, order]
    uu = u[:, order]
    mag = np.abs(g)
    inband = mag[ok[:, order]]
    floor = float(np.partition(inband, inband.size // 4)[inband.size // 4]) if inband.size else 0.0
    thr = np.maximum(SIGNIFICANT_FRAC * mag.max(axis=1), 2.0 * floor)
    thr = np.where(thr > 0, thr, np.inf)
    first_pos, mask_pos = _outermost_lobe(g, floor, thr, 1.0)
    first_neg, mask_neg = _outermost_lobe(g, floor, thr, -1.0)
    k = g.shape[1]
    has_pos, has_neg = first_pos < k, first_neg < k
    # the outer sign, by a vote: the sign of the outermost significant lobe row by row
    pos_out = int(np.sum((first_pos < first_neg) & has_pos))
    neg_out = int(np.sum((first_neg < first_pos) & has_neg))
    mask = mask_pos if pos_out >= neg_out else mask_neg
    both = has_pos & has_neg
    if np.sum(both) > TWO_LOBE_FRAC * max(int(np.sum(has_pos | has_neg)), 1):
        c_pos, _ = _centroids(np.where(mask_pos, mag, 0.0), uu)
        c_neg, _ = _centroids(np.where(mask_neg, mag, 0.0), uu)
        if float(np.median(np.abs(c_pos - c_neg)[both])) <= resolved_px:
            mask = mask_pos | mask_neg  # an unresolved stripe's band: both of its steps, on every row
    uc, wsum = _centroids(np.where(mask, mag - floor, 0.0), uu)
    return uc, wsum


def _weighted_line(v: np.ndarray, u: np.ndarray, w: np.ndarray) -> tuple[float, float] | None:
    """Weighted least squares ``u = a + b v`` in closed form (about the weighted mean row, for
    conditioning); None when the rows do not span a line."""
    sw = float(w.sum())
    if sw <= 0:
        return None
    vm = float(w @ v) / sw
    um = float(w @ u) / sw
    dv = v - vm
    svv = float(w @ (dv * dv))
    if svv <= 1e-9 * sw:
        return None
    b = float(w @ (dv * (u - um))) / svv
    return um - b * vm, b


def refit_line(grad: tuple[np.ndarray, np.ndarray], crop: Crop, line: Line, band_px: float,
               v_lo: float, v_hi: float, outward: float, iterations: int = 3, min_points: int = 12,
               reject_px: float = 1.5, max_move_px: float = 0.5) -> Line:
    """``line`` (frame px) refitted to the gradient of the crop (``grad`` from :func:`across_gradient`)
    within ``band_px`` (crop px) of it, on crop rows ``v_lo..v_hi``; ``line`` itself when the refit
    is refused (see the module's docstring). ``outward``: +1 if the outside of the runway is towards
    +u (the right sideline), -1 for the left one."""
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
    b0 = -s / c
    a0 = r_crop / c
    a, b = a0, b0
    k = int(np.ceil(band_px / max(abs(c), 0.2))) + 1  # the band measured along the row
    offs = np.arange(-k, k + 1, dtype=np.float64)
    for _ in range(max(1, iterations)):
        u = np.round((a + b * vs)[:, None] + offs[None, :])
        ok = (u >= 0) & (u <= w - 1) & (np.abs((u - (a + b * vs)[:, None]) * c) <= band_px)
        ui = np.clip(u, 0, w - 1).astype(np.intp)
        vi = np.broadcast_to(vs[:, None].astype(np.intp), u.shape)
        gn = gx[vi, ui] * c + gy[vi, ui] * s
        uc, row_w = _row_edges(gn, u, ok, outward, RESOLVED_PX * crop.scale)
        good = row_w > 0
        if int(good.sum()) < min_points:
            return line
        uc = uc[good]
        vv, ww = vs[good], row_w[good]
        # weighted least squares of u = a + b v, Tukey-reweighted; the weights start from the
        # residuals to the current line (the edge-pixel fit at first), not from a plain least
        # squares, so a run of rows off the edge (the threshold's markings, a blast pad, a
        # taxiway) cannot drag the first solution halfway to itself and then keep its weight
        ends = vv[[0, -1]]
        fit_ends = a + b * ends
        res = np.abs(uc - a - b * vv)
        for _ in range(8):
            rw = np.clip(1.0 - (res / reject_px) ** 2, 0.0, None) ** 2
            if int((rw > 0).sum()) < max(min_points, int(SUPPORT_FRAC * vs.size)):
                return line  # too few rows agree with any one line: no single edge in the band
            sol = _weighted_line(vv, uc, ww * rw)
            if sol is None:
                return line
            res = np.abs(uc - sol[0] - sol[1] * vv)
            prev, fit_ends = fit_ends, sol[0] + sol[1] * ends
            if float(np.abs(fit_ends - prev).max()) < CONVERGED_PX:
                break
        a, b = sol
        if np.array_equal(u, np.round((a + b * vs)[:, None] + offs[None, :])):
            break  # the band would sample the same pixels: the next pass would give the same line
    # the refit must stay within the band it was measured in, at both ends of the rows
    moved = np.abs((a + b * vs[[0, -1]]) - (a0 + b0 * vs[[0, -1]])) * abs(c)
    if float(moved.max()) > min(band_px, max_move_px * crop.scale):
        return line
    fit = line_from_points(np.array([a + b * lo, float(lo)]), np.array([a + b * hi, float(hi)]))
    return line_to_frame(fit, crop.origin, crop.scale)
