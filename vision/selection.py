"""Choosing the left/right sideline pair among the candidate lines of a RoI, by geometry.

The strongest near-vertical line on each side of the RoI is often not a sideline on real
runways: the centreline paint, the edge of a paved shoulder, a turn pad or a taxiway edge can
all outvote it. Here every left candidate is paired with every right candidate and each pair is
scored on what a runway must look like (lower cost is better):

* **Vanishing point.** Runway-parallel lines meet at the runway's vanishing point. With an
  expected one (the prior sidelines' crossing: the Kalman prediction or the RoI polygon's sides)
  each line's angle is compared with that of the line through its own crossing of the reference
  row and the expected point; with only the horizon known (intrinsics and attitude, a box RoI)
  the pair's crossing is compared with the horizon. Pairs that diverge up the image are dropped.
* **Surface.** Between the two lines lies runway: its robust colour (median) and spread define
  "runway-like". Each line must bound that surface: the strip just outside it must not look like
  runway (a line with runway on both sides is the centreline or paint on the runway, and the pair
  is dropped), and the strip just inside it should (a paved shoulder's outer edge has shoulder,
  not runway, inside it).
* **Width.** With the height and the known runway width (telemetry, the bank's metadata), the
  pair's width in metres is measured on the ground plane and compared with the known width; with
  a (homography) RoI polygon instead, its width on the reference row in pixels is the expectation.
* **Temporal consistency.** With a Kalman prediction, each line's distance and angle from it.

Candidates themselves are gated first (:func:`gate_candidate`): the angle follows the expected
geometry (within ``angle_tol_deg`` of the prior side, so it widens with the runway itself towards
the threshold, where sidelines lie 46-60 degrees from vertical), and a line further outside the
prior sideline than ``shoulder_frac`` of the runway's width is no sideline. The photometric tests
run on the crop (BGR, nearest-pixel samples on ``rows`` rows between the RoI's near and far edges),
so their cost does not grow with the frame.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vision.edges import Crop
from vision.types import Line

__all__ = ["Expectation", "PairChoice", "SelectionConfig", "choose_pair", "ground_widths_m", "horizon_line"]


@dataclass(frozen=True)
class SelectionConfig:
    """Weights and tolerances of the pair score (see the module docstring).

    per_side: strongest candidates per side that are paired. angle_tol_deg: a candidate's angle from
    the prior side's. max_from_vertical_deg: no candidate beyond this (threshold bars, field edges).
    shoulder_frac: candidates further outside the prior sideline than this fraction of the width
    are dropped. vp_tol_deg / horizon_tol_deg: the scale of the vanishing point costs. width_tol:
    the implied/expected width ratio that costs 1 (log scale). min_contrast: a strip whose median
    colour is closer than this (BGR distance, grey levels) to the runway's "looks like runway"; a
    line with runway outside it on more than ``max_runway_rows`` of its rows is no boundary. strip_px: width of the
    strips sampled either side of a line (crop px, starting ``gap_px`` from it).
    """

    per_side: int = 6
    distinct_px: float = 2.5  # candidates this close (frame px on the reference row) and
    distinct_deg: float = 2.5  # this parallel to a stronger one are the same line
    angle_tol_deg: float = 15.0
    max_from_vertical_deg: float = 80.0
    shoulder_frac: float = 0.35
    # a prior pair narrower than this fraction of the RoI outline's width on the reference row (half
    # of it for a box RoI) has collapsed (the filter overshot, or one side locked onto the other's
    # edge): it gates neither the width nor the vanishing point, so the next measurement can recover
    min_prior_width_frac: float = 0.5
    vp_tol_deg: float = 3.0
    horizon_tol_deg: float = 3.0
    width_tol: float = 0.2
    min_contrast: float = 10.0
    max_runway_rows: float = 0.6  # a line with runway outside it on more of its rows bounds nothing
    strip_px: float = 6.0
    gap_px: float = 1.5
    rows: int = 24
    w_vp: float = 1.0
    w_width: float = 1.0
    w_surface: float = 1.0
    w_prior: float = 1.0
    w_votes: float = 0.5

    def __post_init__(self) -> None:
        if self.per_side < 1 or self.rows < 4:
            raise ValueError(f"per_side must be >= 1 and rows >= 4, got {self.per_side}, {self.rows}")
        if not 0 < self.max_from_vertical_deg < 90 or not self.angle_tol_deg > 0:
            raise ValueError("max_from_vertical_deg must be in (0, 90) and angle_tol_deg > 0, got "
                             f"{self.max_from_vertical_deg}, {self.angle_tol_deg}")
        if not self.width_tol > 0 or not self.strip_px > 0:
            raise ValueError(f"width_tol and strip_px must be > 0, got {self.width_tol}, {self.strip_px}")


@dataclass(frozen=True)
class Expectation:
    """What the pipeline expects to see, each part optional.

    prior_left/right: expected sidelines (frame px); ``from_prediction`` says they are the Kalman
    prediction (temporal term) rather than the RoI polygon's sides. vanishing_point: expected (px).
    horizon: the horizon line (px) from intrinsics and attitude. width_px: expected width on the
    reference row. For the metric width: ``K``, ``up_cam`` (camera axes), ``height_m`` and
    ``runway_width_m``, all needed.
    """

    prior_left: Line | None = None
    prior_right: Line | None = None
    from_prediction: bool = False
    vanishing_point: np.ndarray | None = None
    horizon: Line | None = None
    width_px: float | None = None
    K: np.ndarray | None = None
    up_cam: np.ndarray | None = None
    height_m: float | None = None
    runway_width_m: float | None = None

    @property
    def metric(self) -> bool:
        return (self.K is not None and self.up_cam is not None and self.height_m is not None
                and self.height_m > 0 and self.runway_width_m is not None)


@dataclass(frozen=True)
class PairChoice:
    """The chosen lines (None where a side had no acceptable candidate), the cost of the choice and
    why candidates were turned down (counts by reason, for notes and tests)."""

    left: Line | None
    right: Line | None
    cost: float
    rejected: dict[str, int]


def horizon_line(K: np.ndarray, up_cam: np.ndarray) -> Line | None:
    """The horizon (image of the directions orthogonal to ``up_cam``): ``l = K^-T up``."""
    lh = np.linalg.inv(np.asarray(K, np.float64)).T @ np.asarray(up_cam, np.float64)
    n = math.hypot(lh[0], lh[1])
    if n < 1e-12:
        return None  # looking straight down: no horizon in the image
    theta = math.atan2(lh[1], lh[0])
    return Line.canonical(-lh[2] / n, theta)


def ground_widths_m(left: list[Line], right: list[Line], K: np.ndarray, up_cam: np.ndarray,
                    height_m: float) -> np.ndarray:
    """``(len(left), len(right))`` width (m) each pair implies on the level ground ``height_m``
    below a pinhole camera (NaN where degenerate): each line's plane meets the ground in a 3D line;
    the pair's mean direction gives the lateral axis and the lines' lateral positions their width."""
    g = np.asarray(up_cam, np.float64)
    g = g / np.linalg.norm(g)

    def normals(lines: list[Line]) -> np.ndarray:
        h = np.array([ln.homogeneous() for ln in lines]).reshape(-1, 3)
        n = h @ np.asarray(K, np.float64)  # the back-projected plane of image line l is K^T l
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    nl, nr = normals(left), normals(right)

    def directions(n: np.ndarray) -> np.ndarray:
        d = np.cross(n, g)
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        return d * np.where(d[:, 2:3] < 0, -1.0, 1.0)  # away from the camera

    dl, dr = directions(nl), directions(nr)
    d = dl[:, None, :] + dr[None, :, :]
    d /= np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-12)
    e = np.cross(d, g)  # to the right of the runway direction
    with np.errstate(divide="ignore", invalid="ignore"):
        sl = (nl @ g)[:, None] / np.einsum("ik,ijk->ij", nl, e)
        sr = (nr @ g)[None, :] / np.einsum("jk,ijk->ij", nr, e)
    w = height_m * (sr - sl)
    return np.where(np.isfinite(w) & (w > 0), w, np.nan)


def _median(x: np.ndarray, axis: int, keepdims: bool = False) -> np.ndarray:
    """``np.median(x, axis)`` of a NaN-free array, same bits: the middle element, or the mean of the
    two middle ones, i.e. ``(a + b) / 2`` in the array's dtype (what ``np.mean`` of two gives). Without
    the NaN check and generic reduction of ``np.median``, which cost ~60 us a call on these small arrays."""
    x = np.asarray(x)
    n = x.shape[axis]
    if n == 0 or not np.issubdtype(x.dtype, np.floating):
        return np.median(x, axis=axis, keepdims=keepdims)
    k = n // 2
    if n % 2:
        out = np.partition(x, k, axis=axis).take(k, axis=axis)
    else:
        p = np.partition(x, (k - 1, k), axis=axis)
        out = (p.take(k - 1, axis=axis) + p.take(k, axis=axis)) / 2
    return np.expand_dims(out, axis) if keepdims else out


def _angle_diff(a: float, b: float) -> float:
    """a - b for line angles (mod pi), in (-pi/2, pi/2]."""
    d = (a - b) % math.pi
    return d - math.pi if d > math.pi / 2 else d


def gate_candidate(line: Line, prior: Line | None, v_ref: float, width_px: float | None,
                   cfg: SelectionConfig) -> str | None:
    """Why ``line`` (frame px) cannot be this side's sideline, or None if it may be."""
    if abs(line.theta) > math.radians(cfg.max_from_vertical_deg):
        return "angle"
    if prior is None:
        return None
    if abs(_angle_diff(line.theta, prior.theta)) > math.radians(cfg.angle_tol_deg):
        return "angle"
    if width_px is not None and width_px > 0:
        du = abs(line.u_at(v_ref) - prior.u_at(v_ref))
        if du > cfg.shoulder_frac * width_px:
            return "beyond shoulder"
    return None


class _Sampler:
    """Nearest-pixel colour samples of a crop at ``rows`` rows between two crop rows; points off the
    crop are clamped to its border (the crop has a margin around the RoI)."""

    def __init__(self, crop: Crop, v_lo: float, v_hi: float, rows: int) -> None:
        self.img = crop.image
        self.h, self.w = self.img.shape[:2]
        self.crop = crop
        lo, hi = max(0.0, v_lo), min(self.h - 1.0, v_hi)
        if hi - lo < 2:
            lo, hi = 0.0, self.h - 1.0
        self.v = np.linspace(lo, hi, rows)  # crop rows
        self.vi = np.round(self.v).astype(np.intp)

    def u(self, lines: list[Line]) -> np.ndarray:
        """``(N, rows)`` crop u of frame lines on the sample rows (a far-off value for a horizontal one)."""
        if not lines:
            return np.zeros((0, self.v.size))
        th = np.array([ln.theta for ln in lines])
        r = np.array([ln.r for ln in lines])
        c = np.cos(th)
        c = np.where(np.abs(c) < 1e-9, 1e-9, c)
        sc, (ox, oy) = self.crop.scale, self.crop.origin
        v_frame = self.v / sc + oy
        return ((r[:, None] - v_frame[None, :] * np.sin(th)[:, None]) / c[:, None] - ox) * sc

    def at(self, u: np.ndarray) -> np.ndarray:
        """``(..., rows, K, 3)`` float32 colours at crop columns ``u`` of shape ``(..., rows, K)``."""
        ui = np.clip(np.round(u), 0, self.w - 1).astype(np.intp)
        vi = np.broadcast_to(self.vi.reshape((1,) * (u.ndim - 2) + (-1, 1)), u.shape)
        return self.img[vi, ui].astype(np.float32)


@functools.lru_cache(maxsize=32)
def _linspace(lo: float, hi: float, n: int) -> np.ndarray:
    """``np.linspace(lo, hi, n)``, made once (read-only): the fixed sample offsets of every frame."""
    x = np.linspace(lo, hi, n)
    x.flags.writeable = False
    return x


def _strips(smp: _Sampler, u: np.ndarray, cfg: SelectionConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(N, rows, 3)`` median colours, row by row, of the strips left and right of each line (``u``
    ``(N, rows)`` crop u), from one gather of both strips' samples."""
    offs = cfg.gap_px + _linspace(0.0, cfg.strip_px, 4)
    both = np.concatenate([-offs, offs])  # left of the line, then right
    k = offs.size
    samples = smp.at(u[:, :, None] + both[None, None, :])  # (N, rows, 2k, 3)
    return _median(samples[:, :, :k], axis=2), _median(samples[:, :, k:], axis=2)


def choose_pair(left: list[tuple[Line, float]], right: list[tuple[Line, float]], crop: Crop,
                v_ref: float, v_near: float, v_far: float, expect: Expectation,
                cfg: SelectionConfig) -> PairChoice:
    """The best (left, right) pair of candidate ``(line, votes)`` lists (frame px), see the module
    docstring. ``v_near``/``v_far``: frame rows of the RoI's near and far edges (the photometric
    samples lie between them). Without any acceptable pair, each side gets its best single line that
    bounds a runway-like surface on its inner side (by the per-line terms)."""
    rejected: dict[str, int] = {}
    L = _distinct(left, v_ref, cfg)
    R = _distinct(right, v_ref, cfg)
    if not L and not R:
        return PairChoice(None, None, math.inf, rejected)
    sc, oy = crop.scale, crop.origin[1]
    smp = _Sampler(crop, (min(v_near, v_far) - oy) * sc, (max(v_near, v_far) - oy) * sc, cfg.rows)
    lines_l, lines_r = [ln for ln, _ in L], [ln for ln, _ in R]
    uL, uR = smp.u(lines_l), smp.u(lines_r)
    vmax = max(v for _, v in L + R)
    lc = np.array([_line_cost(ln, v, vmax, expect.prior_left, v_ref, expect, cfg) for ln, v in L])
    rc = np.array([_line_cost(ln, v, vmax, expect.prior_right, v_ref, expect, cfg) for ln, v in R])
    left_of, right_of = _strips(smp, np.concatenate([uL, uR]), cfg)  # both sides' lines at once
    nl = len(lines_l)
    out_l, in_l = left_of[:nl], right_of[:nl]
    out_r, in_r = right_of[nl:], left_of[nl:]
    if L and R:
        cost, why = _pair_costs(lines_l, lines_r, uL, uR, smp, (out_l, in_l, out_r, in_r), v_ref, expect, cfg)
        for reason in why[why != ""]:
            rejected[str(reason)] = rejected.get(str(reason), 0) + 1
        total = np.where(why == "", cost + lc[:, None] + rc[None, :], np.inf)
        i, j = np.unravel_index(int(np.argmin(total)), total.shape)
        if np.isfinite(total[i, j]):
            return PairChoice(lines_l[i], lines_r[j], float(total[i, j]), rejected)
    # No acceptable pair: each side's best single line with a runway-like surface inside it.
    out: dict[int, Line | None] = {-1: None, 1: None}
    cost_sum = 0.0
    for side, lines, costs, outer, inner in ((-1, lines_l, lc, out_l, in_l), (1, lines_r, rc, out_r, in_r)):
        if not lines:
            continue
        runway_rows = np.linalg.norm(outer - _median(inner, axis=1, keepdims=True), axis=-1) < cfg.min_contrast
        ok = np.mean(runway_rows, axis=1) <= cfg.max_runway_rows
        if not ok.any():
            ok[:] = True  # no line bounds a distinct surface: no evidence either way
        rejected["runway on both sides"] = rejected.get("runway on both sides", 0) + int((~ok).sum())
        if ok.any():
            k = int(np.argmin(np.where(ok, costs, np.inf)))
            out[side] = lines[k]
            cost_sum += float(costs[k])
    return PairChoice(out[-1], out[1], cost_sum if (out[-1] or out[1]) else math.inf, rejected)


def _distinct(cands: list[tuple[Line, float]], v_ref: float, cfg: SelectionConfig) -> list[tuple[Line, float]]:
    """The ``per_side`` strongest candidates that are not near-duplicates of a stronger one (one
    Hough peak smears over neighbouring cells and would crowd out a weaker, distinct line)."""
    out: list[tuple[Line, float]] = []
    u_out: list[float] = []
    tol = math.radians(cfg.distinct_deg)
    for ln, v in sorted(cands, key=lambda lv: -lv[1]):
        u = ln.u_at(v_ref)
        if any(abs(u - uk) <= cfg.distinct_px and abs(_angle_diff(ln.theta, k.theta)) <= tol
               for (k, _), uk in zip(out, u_out, strict=True)):
            continue
        out.append((ln, v))
        u_out.append(u)
        if len(out) == cfg.per_side:
            break
    return out


def _line_cost(ln: Line, votes: float, vmax: float, prior: Line | None, v_ref: float, expect: Expectation,
               cfg: SelectionConfig) -> float:
    """Per-line terms: weakness (votes), the angle against the expected vanishing point, and the
    distance from the Kalman prediction."""
    c = cfg.w_votes * (1.0 - votes / vmax)
    u_ref = ln.u_at(v_ref)
    if expect.vanishing_point is not None:
        vp = np.asarray(expect.vanishing_point, np.float64)
        du, dv = vp[0] - u_ref, vp[1] - v_ref
        if dv < 0:  # the vanishing point is up the image
            th_vp = math.atan2(du, -dv)  # angle from vertical, top leaning right positive
            c += cfg.w_vp * (math.degrees(_angle_diff(ln.theta, th_vp)) / cfg.vp_tol_deg) ** 2
    if expect.from_prediction and prior is not None:
        du = u_ref - prior.u_at(v_ref)
        scale = max(4.0, 0.12 * (expect.width_px or 40.0))
        c += cfg.w_prior * ((du / scale) ** 2 + (math.degrees(_angle_diff(ln.theta, prior.theta)) / 6.0) ** 2)
    return c


def _pair_costs(lines_l: list[Line], lines_r: list[Line], uL: np.ndarray, uR: np.ndarray, smp: _Sampler,
                strips: tuple[np.ndarray, ...], v_ref: float, expect: Expectation,
                cfg: SelectionConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(NL, NR)`` pair costs without the per-line terms, and why each impossible pair is ("" if it
    is possible)."""
    nl, nr = len(lines_l), len(lines_r)
    why = np.full((nl, nr), "", dtype=object)
    cost = np.zeros((nl, nr))
    gap = uR[None, :, :] - uL[:, None, :]  # (NL, NR, rows)
    ref_l = np.array([ln.u_at(v_ref) for ln in lines_l])
    ref_r = np.array([ln.u_at(v_ref) for ln in lines_r])
    w_ref = ref_r[None, :] - ref_l[:, None]
    why[(gap.min(axis=2) <= 1.0) | ~(w_ref > 0)] = "lines cross inside the RoI"
    hl = np.array([ln.homogeneous() for ln in lines_l])
    hr = np.array([ln.homogeneous() for ln in lines_r])
    # (NL, NR, 3) homogeneous crossings: np.cross's products and differences, without its overhead
    a0, a1, a2 = (hl[:, k, None] for k in range(3))
    b0, b1, b2 = (hr[None, :, k] for k in range(3))
    x = np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
    th_l = np.array([ln.theta for ln in lines_l])
    th_r = np.array([ln.theta for ln in lines_r])
    dth = np.abs((th_l[:, None] - th_r[None, :] + math.pi / 2) % math.pi - math.pi / 2)
    finite = np.abs(x[..., 2]) > 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        v_x = np.where(finite, x[..., 1] / np.where(finite, x[..., 2], 1.0), np.nan)
        u_x = np.where(finite, x[..., 0] / np.where(finite, x[..., 2], 1.0), np.nan)
    diverge = finite & (v_x > v_ref) & (dth > math.radians(1.0))
    why[(why == "") & diverge] = "lines diverge up the image"
    # the surface between each pair: its runway colour, from samples away from the lines
    fr = _linspace(0.2, 0.8, 5)
    inter = smp.at(uL[:, None, :, None] + fr * gap[..., None])  # (NL, NR, rows, F, 3)
    inter = inter.reshape(nl, nr, -1, 3)
    med = _median(inter, axis=-2)  # (NL, NR, 3) the runway's colour
    out_l, in_l, out_r, in_r = strips  # (N, rows, 3)
    m = med[:, :, None, :]
    # per row, the strips' contrast with the runway colour: (NL, NR, rows)
    d_out_l = np.linalg.norm(out_l[:, None] - m, axis=-1)
    d_out_r = np.linalg.norm(out_r[None, :] - m, axis=-1)
    # a line with runway on both sides along most of its length is paint on the runway (a turn
    # pad or a taxiway joining the runway puts asphalt outside a true sideline on a few rows only)
    both = ((np.mean(d_out_l < cfg.min_contrast, axis=-1) > cfg.max_runway_rows)
            | (np.mean(d_out_r < cfg.min_contrast, axis=-1) > cfg.max_runway_rows))
    c_out_l, c_out_r = _median(d_out_l, axis=-1), _median(d_out_r, axis=-1)
    c_in_l = _median(np.linalg.norm(in_l[:, None] - m, axis=-1), axis=-1)
    c_in_r = _median(np.linalg.norm(in_r[None, :] - m, axis=-1), axis=-1)
    if np.any((why == "") & ~both):
        why[(why == "") & both] = "runway on both sides"
    # else: no pair bounds a distinct surface (low contrast, haze): no evidence either way
    for c_in, c_out in ((c_in_l, c_out_l), (c_in_r, c_out_r)):
        cost += cfg.w_surface * 2.0 * np.clip(c_in / np.maximum(c_out, cfg.min_contrast), 0.0, 1.0)
    if expect.metric:
        wm = ground_widths_m(lines_l, lines_r, expect.K, expect.up_cam, float(expect.height_m))
        why[(why == "") & ~np.isfinite(wm)] = "degenerate width"
        with np.errstate(invalid="ignore", divide="ignore"):
            cost += cfg.w_width * np.nan_to_num(np.log(wm / expect.runway_width_m) / math.log1p(cfg.width_tol)) ** 2
    elif expect.width_px:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.log(np.where(w_ref > 0, w_ref, np.nan) / expect.width_px)
        cost += cfg.w_width * np.nan_to_num(ratio / math.log1p(1.5 * cfg.width_tol)) ** 2
    if expect.vanishing_point is None and expect.horizon is not None:
        # only the horizon is known: the pair should meet on it
        f = float(expect.K[0, 0]) if expect.K is not None else 1000.0
        n = expect.horizon.normal
        d = np.abs(u_x * n[0] + v_x * n[1] - expect.horizon.r)
        cost += cfg.w_vp * np.nan_to_num(d / (f * math.tan(math.radians(cfg.horizon_tol_deg)))) ** 2
    return cost, why
