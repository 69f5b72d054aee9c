"""The runway at night from its lights: two converging rows of edge lights -> a runway quadrilateral.

At night feature matching has little to hold on to (the scene sits in the bottom grey levels), but
a lit runway draws a known geometry: the edge lights are two straight rows of evenly spaced points
(lines in a pinhole image, parallel on the ground, so they meet at the runway's vanishing point
above the runway), the threshold bar is a row across their near ends and the approach lights run on
below it. This module needs only the frame:

1. **Blobs**: a white top-hat of the brightest channel (coloured threshold / end lights count)
   leaves point lights; connected components small enough to be a light give weighted centroids.
2. **Rows**: greedy RANSAC over point pairs: the line with the most points within ``line_tol_px``
   (keeping the longest run without a gap wider than ``max_gap_frac`` of the diagonal) is taken,
   its points removed, and so on.
3. **Edge pair**: among steep rows, pairs left/right of each other that overlap in image height,
   start and stop level with each other and converge upwards; the score is their point count
   (level with each other), and a pair a flat row (the threshold bar) joins at its near ends ranks
   above any pair without: a parallel runway's approach lights and ours also make two converging
   rows, but no bar joins them. The approach
   centreline converges at the same point but lies below the threshold, so it fails the overlap.
   Rows between the chosen pair and converging with it (centreline lights) do not replace it.
4. **Polygon**: each row's nearest and farthest point projected on its line give the corners,
   near-left, near-right, far-right, far-left (the order of vision.types.Roi).

The detector only answers when the frame is dark (median grey at most ``max_median_grey``): by
day bright points are glints and paint, and matching does better.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vision.surf import as_gray_u8

__all__ = ["LightRow", "LightsRoiConfig", "LightsRoiResult", "find_runway_lights", "light_blobs", "light_rows"]


@dataclass(frozen=True)
class LightsRoiConfig:
    """Thresholds of the light-pattern detector (pixels of the work image, see ``work_width``).

    tophat_px: structuring element of the top-hat (a light is smaller). min_contrast: top-hat grey
    levels a light stands above its surroundings. max_points: brightest light points kept.
    line_tol_px: distance of a light from its row. min_row_points: light points in a row (one per
    ``cell_px`` cell of lit pixels). max_gap_frac: largest gap in a row, fraction of the diagonal.
    max_rows: rows extracted. min_steep_deg: an edge row's angle from the horizontal.
    max_median_grey: the frame must be this dark (255: always try). work_width: wider frames are
    searched max-pooled by a whole factor down to about this width (a light keeps its peak, which an
    area resize would spread out).
    """

    tophat_px: int = 7
    min_contrast: float = 40.0
    max_points: int = 200
    line_tol_px: float = 1.5
    min_row_points: int = 5
    max_gap_frac: float = 0.1
    max_rows: int = 12
    min_steep_deg: float = 10.0
    max_median_grey: float = 100.0
    work_width: int = 640
    cell_px: int = 2

    def __post_init__(self) -> None:
        if self.tophat_px < 3 or self.tophat_px % 2 == 0:
            raise ValueError(f"tophat_px must be an odd number >= 3, got {self.tophat_px}")
        if self.min_row_points < 3:
            raise ValueError(f"min_row_points must be >= 3 (two points make any line), got {self.min_row_points}")
        if not self.line_tol_px > 0:
            raise ValueError(f"line_tol_px must be > 0, got {self.line_tol_px}")


@dataclass(frozen=True)
class LightRow:
    """A straight row of lights: unit ``direction`` (pointing up the image: y decreasing), a point on
    it, and the ``(n, 2)`` light centres, ordered from near (bottom) to far."""

    point: np.ndarray
    direction: np.ndarray
    lights: np.ndarray

    @property
    def steep(self) -> float:
        """Angle from the image horizontal, degrees."""
        return float(np.degrees(np.arcsin(min(1.0, abs(self.direction[1])))))

    def x_at(self, y: float) -> float:
        t = (y - self.point[1]) / self.direction[1]
        return float(self.point[0] + t * self.direction[0])

    def ends(self) -> tuple[np.ndarray, np.ndarray]:
        """The nearest and farthest light projected on the line."""
        t = (self.lights - self.point) @ self.direction
        return self.point + t.min() * self.direction, self.point + t.max() * self.direction


@dataclass(frozen=True)
class LightsRoiResult:
    """``polygon`` ``(4, 2)`` near-left, near-right, far-right, far-left, or None with ``reason``."""

    polygon: np.ndarray | None
    reason: str
    n_lights: int
    rows: tuple[LightRow, ...]
    edges: tuple[LightRow, LightRow] | None = None


def _pool_factor(width: int, cfg: LightsRoiConfig) -> int:
    return max(1, int(np.ceil(width / cfg.work_width - 1e-9)))


def _brightest(image: np.ndarray, factor: int) -> np.ndarray:
    """The brightest channel, max-pooled by ``factor`` (edge rows and columns that do not fill a
    block are dropped)."""
    if image.ndim == 3 and image.shape[2] >= 3:
        b, g, r = cv2.split(np.ascontiguousarray(image[..., :3]))
        bright = cv2.max(cv2.max(b, g), r)  # OpenCV: numpy's strided reductions are ~20x slower here
    else:
        bright = as_gray_u8(image)
    if factor > 1:  # a block's maximum: dilate anchored at the block's first pixel, then subsample
        h, w = (bright.shape[0] // factor) * factor, (bright.shape[1] // factor) * factor
        kernel = np.ones((factor, factor), np.uint8)
        bright = np.ascontiguousarray(cv2.dilate(bright, kernel, anchor=(0, 0))[:h:factor, :w:factor])
    return bright


def _light_mask(image: np.ndarray, cfg: LightsRoiConfig) -> tuple[np.ndarray, np.ndarray]:
    """Top-hat of the brightest channel (pooled to the work width) and the mask of pixels
    ``min_contrast`` above it."""
    bright = _brightest(image, _pool_factor(image.shape[1], cfg))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (cfg.tophat_px, cfg.tophat_px))
    top = cv2.morphologyEx(bright, cv2.MORPH_TOPHAT, kernel)
    return top, (top >= cfg.min_contrast).astype(np.uint8)


def light_blobs(image: np.ndarray, config: LightsRoiConfig | None = None) -> np.ndarray:
    """``(N, 2)`` float64 light points (brightest first, at most ``max_points``), in the pooled
    image's pixels (see ``work_width``).

    One point per ``cell_px`` cell of lit pixels (their top-hat-weighted centroid), not one per blob:
    far along a row the lights run together into a streak, which then still gives its row the
    points a line fit needs. Bright areas wider than the top-hat (lit buildings, the sky's glow) do
    not survive the top-hat, and lights that touch (a row running into the threshold bar) need not
    be told apart."""
    cfg = config or LightsRoiConfig()
    top, mask = _light_mask(image, cfg)
    ys, xs = np.nonzero(mask)
    if not len(xs):
        return np.zeros((0, 2))
    w = top[ys, xs].astype(np.float64)
    c = cfg.cell_px
    cells_x = -(-top.shape[1] // c)
    cell = (ys // c) * cells_x + xs // c
    uniq, inv = np.unique(cell, return_inverse=True)
    sw = np.bincount(inv, w, len(uniq))
    cx = np.bincount(inv, w * xs, len(uniq)) / sw
    cy = np.bincount(inv, w * ys, len(uniq)) / sw
    order = np.argsort(-sw, kind="stable")[: cfg.max_points]
    return np.stack([cx[order], cy[order]], axis=1)


def _best_line(pts: np.ndarray, cfg: LightsRoiConfig, max_gap: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The line through two of ``pts`` with the most points within tolerance: ``(indices of its
    points in their longest gap-free run, unit normal)``, or None when no line has enough."""
    n = len(pts)
    if n < cfg.min_row_points:
        return None
    i, j = np.triu_indices(n, 1)
    d = pts[j] - pts[i]
    length = np.hypot(d[:, 0], d[:, 1])
    # pairs too close give a poor direction, pairs far apart are rarely on one row: both are skipped
    ok = (length >= 6.0) & (length <= 3.0 * max_gap)
    i, j, d, length = i[ok], j[ok], d[ok], length[ok]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / length[:, None]
    best_count, best = 0, None
    for s in range(0, len(i), 4096):  # chunks keep the (pairs x points) distances small
        nrm, p0 = normal[s:s + 4096], pts[i[s:s + 4096]]
        dist = np.abs(pts @ nrm.T - np.einsum("pk,pk->p", nrm, p0)[None, :]).T
        counts = (dist <= cfg.line_tol_px).sum(axis=1)
        k = int(np.argmax(counts))
        if counts[k] > best_count:
            best_count, best = int(counts[k]), s + k
    if best is None or best_count < cfg.min_row_points:
        return None
    nrm, p0 = normal[best], pts[i[best]]
    idx = np.flatnonzero(np.abs((pts - p0) @ nrm) <= cfg.line_tol_px)
    idx = _longest_run(pts, idx, nrm, max_gap)
    if len(idx) < cfg.min_row_points:
        return None
    return idx, nrm


def _longest_run(pts: np.ndarray, idx: np.ndarray, normal: np.ndarray, max_gap: float) -> np.ndarray:
    along = pts[idx] @ np.array([normal[1], -normal[0]])
    order = np.argsort(along)
    gaps = np.diff(along[order])
    cuts = np.flatnonzero(gaps > max_gap)
    starts = np.concatenate([[0], cuts + 1])
    stops = np.concatenate([cuts + 1, [len(order)]])
    k = int(np.argmax(stops - starts))
    return idx[order[starts[k]:stops[k]]]


def _row(pts: np.ndarray) -> LightRow:
    """Total least squares line through ``pts``, direction pointing up the image."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    d = vt[0]
    if d[1] > 0 or (d[1] == 0 and d[0] < 0):
        d = -d
    order = np.argsort(-(pts[:, 1]))  # near (bottom) first
    return LightRow(c, d, pts[order])


def light_rows(points: np.ndarray, shape: tuple[int, int], config: LightsRoiConfig | None = None) -> list[LightRow]:
    """Straight rows of lights among ``points`` (greedy, most points first). A row is found among
    the points no earlier row took, then given back every point on its line: lights where two rows
    cross (an edge row's first lights on the threshold bar) belong to both."""
    cfg = config or LightsRoiConfig()
    max_gap = cfg.max_gap_frac * float(np.hypot(*shape))
    left = points.copy()
    rows: list[LightRow] = []
    while len(rows) < cfg.max_rows:
        found = _best_line(left, cfg, max_gap)
        if found is None:
            break
        idx, _ = found
        row = _row(left[idx])
        normal = np.array([-row.direction[1], row.direction[0]])
        on = np.flatnonzero(np.abs((points - row.point) @ normal) <= cfg.line_tol_px)
        on = _longest_run(points, on, normal, max_gap)
        rows.append(_row(points[on]) if len(on) >= len(idx) else row)
        left = np.delete(left, idx, axis=0)
    return rows


# Pairs joined by a threshold bar rank above every pair without one (scores are light counts, < 10^4).
_BAR_BONUS = 1e4


def _span(r: LightRow) -> float:
    return float(r.lights[:, 1].max() - r.lights[:, 1].min())


def _pair_score(a: LightRow, b: LightRow, flats: list[LightRow], tol: float) -> float | None:
    """Score of ``a`` (left) and ``b`` (right) as the two edge rows, None when they cannot be."""
    ya = (a.lights[:, 1].min(), a.lights[:, 1].max())
    yb = (b.lights[:, 1].min(), b.lights[:, 1].max())
    lo, hi = max(ya[0], yb[0]), min(ya[1], yb[1])
    shorter, longer = sorted((ya[1] - ya[0], yb[1] - yb[0]))
    if hi - lo < 0.5 * shorter or hi - lo < 0.35 * longer or shorter <= 0:
        return None  # one is not beside the other (e.g. the approach centreline below the threshold)
    if not a.x_at(hi) < b.x_at(hi) - tol:
        return None
    near_w, far_w = b.x_at(hi) - a.x_at(hi), b.x_at(lo) - a.x_at(lo)
    if not 0.9 * near_w > far_w > 0:
        return None  # parallel rows on the ground converge up the image (clearly), and do not cross on it
    (na, fa), (nb, fb) = a.ends(), b.ends()
    level = 0.15 * near_w + 2 * tol  # both rows start at the threshold and stop at the far end (roll tilts a little)
    if abs(na[1] - nb[1]) > level or abs(fa[1] - fb[1]) > level:
        return None
    def beside(r: LightRow) -> int:  # lights of a row level with the other (not the approach lights below)
        return int(np.count_nonzero((r.lights[:, 1] >= lo - tol) & (r.lights[:, 1] <= hi + tol)))

    score = float(beside(a) + beside(b))
    bar = _threshold_bar(a, b, flats, tol)
    if bar is not None:  # a threshold bar across the near ends: a runway, not two rows of approach lights
        score += _BAR_BONUS + len(bar.lights)
    return score


def _extent(row: LightRow, lit: np.ndarray, tol: float, max_gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Near and far ends of ``row`` from every lit pixel on its line, in the gap-free run holding its
    lights (far lights merge into streaks that give no blob of their own)."""
    normal = np.array([-row.direction[1], row.direction[0]])
    on = lit[np.abs((lit - row.point) @ normal) <= tol]
    t_rows = (row.lights - row.point) @ row.direction
    t = np.sort(np.concatenate([(on - row.point) @ row.direction, t_rows]))
    lo, hi = t_rows.min(), t_rows.max()
    k = int(np.searchsorted(t, lo))
    while k > 0 and t[k] - t[k - 1] <= max_gap:
        k -= 1
    lo = t[k]
    k = int(np.searchsorted(t, hi, side="right")) - 1
    while k < len(t) - 1 and t[k + 1] - t[k] <= max_gap:
        k += 1
    hi = t[k]
    return row.point + lo * row.direction, row.point + hi * row.direction


def _threshold_bar(left: LightRow, right: LightRow, flats: list[LightRow], tol: float) -> LightRow | None:
    na, nb = left.ends()[0], right.ends()[0]
    width = float(nb[0] - na[0])
    mid = 0.5 * (na + nb)
    for f in flats:
        y_bar = f.point[1] + (mid[0] - f.point[0]) * f.direction[1] / f.direction[0]
        spans = f.lights[:, 0].min() <= na[0] + 0.25 * width and f.lights[:, 0].max() >= nb[0] - 0.25 * width
        if spans and -3 * tol - 0.05 * width <= y_bar - mid[1] <= 3 * tol + 0.25 * width:
            return f
    return None


def _meet(a: LightRow, b: LightRow) -> np.ndarray:
    """Where the lines of two rows cross."""
    m = np.array([a.direction, -b.direction]).T
    t = np.linalg.solve(m, b.point - a.point)
    return a.point + t[0] * a.direction


def find_runway_lights(image: np.ndarray, config: LightsRoiConfig | None = None) -> LightsRoiResult:
    """The runway quadrilateral from the light pattern of a night frame (see the module docstring)."""
    cfg = config or LightsRoiConfig()
    gray = as_gray_u8(image)
    med = float(np.median(gray))
    if med > cfg.max_median_grey:
        return LightsRoiResult(None, f"frame not dark (median grey {med:.0f} > {cfg.max_median_grey:g})", 0, ())
    pts = light_blobs(image, cfg)
    f = _pool_factor(image.shape[1], cfg)
    shape = (gray.shape[0] // f, gray.shape[1] // f)
    rows = light_rows(pts, shape, cfg)
    steep = [r for r in rows if r.steep >= cfg.min_steep_deg]
    flats = [r for r in rows if r.steep < cfg.min_steep_deg]
    best: tuple[float, LightRow, LightRow] | None = None
    for a in steep:
        for b in steep:
            if a is b:
                continue
            s = _pair_score(a, b, flats, cfg.line_tol_px)
            if s is not None and (best is None or s > best[0]):
                best = (s, a, b)
    if best is None:
        return LightsRoiResult(None, f"no pair of converging light rows ({len(pts)} lights, {len(steep)} steep rows)",
                               len(pts), tuple(rows))
    _, left, right = best
    # A long row outside the pair through the same vanishing point is the true edge: the pair held a
    # centreline row (centreline lights, or the approach lights' line continued by the end bar).
    vp = _meet(left, right)
    vp_tol = 0.01 * float(np.hypot(*shape)) + 2 * cfg.line_tol_px
    for r in sorted(steep, key=lambda r: -len(r.lights)):
        if r is left or r is right or abs(float(np.array([-r.direction[1], r.direction[0]]) @ (vp - r.point))) > vp_tol:
            continue
        if _pair_score(r, left, [], cfg.line_tol_px) is not None and _span(r) >= 0.75 * _span(left):
            left = r
        elif _pair_score(right, r, [], cfg.line_tol_px) is not None and _span(r) >= 0.75 * _span(right):
            right = r
    _, mask = _light_mask(image, cfg)
    lit = np.stack(np.nonzero(mask)[::-1], axis=1).astype(np.float64)  # (x, y) of every lit pixel
    max_gap = cfg.max_gap_frac * float(np.hypot(*shape))
    # a streak of far lights has no gaps; a wider step is to other lights on the line's extension
    (nl, fl), (nr, fr) = (_extent(r, lit, cfg.line_tol_px + 0.5, 0.4 * max_gap) for r in (left, right))
    bar = _threshold_bar(left, right, flats, cfg.line_tol_px)
    if bar is not None:  # the threshold bar marks the near edge better than the last edge light
        nl, nr = _meet(left, bar), _meet(right, bar)
    poly = (np.array([nl, nr, fr, fl], np.float64) + 0.5) * f - 0.5  # pooled -> frame pixels
    if not cv2.isContourConvex(poly.astype(np.float32).reshape(-1, 1, 2)):
        return LightsRoiResult(None, "the edge rows' ends do not make a convex quadrilateral", len(pts),
                               tuple(rows), (left, right))
    return LightsRoiResult(poly, "ok", len(pts), tuple(rows), (left, right))
