"""Runway sidelines from an RoI edge map: Hough lines, left/right, the pair, merge, refine.

Two rules choose the sidelines among the Hough lines (``LinesConfig.angle_rule``):

* ``"geometry"`` (default): every line within ``select.angle_tol_deg`` of its side's prior (the
  Kalman prediction, else the RoI polygon's side; none for an axis-aligned box) and not beyond a
  plausible shoulder is a candidate, and :mod:`vision.selection` picks the left/right pair by the
  vanishing point, the surface between the lines, the width and the prediction. The lines within
  ``merge_*`` of each chosen line are merged and the result refined (steps 5 and 6 below).
* ``"paper"``: the paper's method, steps 1 to 6 below (a box RoI is seeded in vision.pipeline with
  the strongest near-vertical line per side).

Steps of the paper's rule (conventions in vision/types.py):

1. ``cv2.HoughLinesWithAccumulator`` on the crop's edge map gives (rho, theta, votes) in crop
   pixels; the vote threshold is a fraction of the expected sideline length (the length of the
   polygon's centre line inside the crop: close in, the threshold end leaves the frame and only
   the part in view can vote), so it adapts to the RoI size.
2. Lines are moved to full-frame (r, theta) (:func:`vision.geometry.line_to_frame`) and made
   canonical; only those within ``max_from_vertical_deg`` (45) of vertical are kept: the
   paper's theta in [pi/4, 3pi/4] rule for the line direction.
3. Each line gets a side from the sign of the cross product of the RoI's centre line (near
   midpoint -> far midpoint) with the vector from the near midpoint to the line's crossing of
   the RoI's middle row: positive is the right.
4. On each side, lines far from the prior sideline (the Kalman prediction, else the polygon's
   edge) are dropped: piano keys, the centreline and the runway strip's edge are parallel to
   the sidelines and would drag a plain mean inwards or outwards.
5. The survivors are merged by a vote-weighted mean of their crossing of the middle row and
   their angle (well-conditioned, unlike a mean of r about the far-away frame origin).
6. The merged line is refined by a robust (Huber) least-squares fit to the edge pixels within
   ``refine_band_px`` of it: Hough's angle is quantised and its peak smeared, a fit to the
   pixels is several times more precise.
7. With ``subpixel`` (off by default), each line is refitted once more, to the grey-level gradient across
   it (:mod:`vision.subpixel`: the outer edge's lobe per row, its sign voted per line, a Tukey fit,
   refused when it moves the line more than ``subpixel_max_move_px``): the edge map is whole pixels,
   and on a small runway (15-20 px wide at 320x240) that quantisation alone costs degrees of angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from vision.edges import Crop
from vision.geometry import intersect, line_from_points, line_to_frame
from vision.hough import hough_lines_with_accumulator
from vision.selection import Expectation, SelectionConfig, choose_pair, gate_candidate
from vision.subpixel import across_gradient, refit_line
from vision.types import HoughLine, Line, Roi

__all__ = ["LinesConfig", "SidelineMeasurement", "find_sidelines", "hough_lines", "merge_lines",
           "refine_line", "side_of", "visible_length"]


@dataclass(frozen=True)
class LinesConfig:
    rho_px: float = 1.0
    theta_deg: float = 0.5
    votes_frac: float = 0.3  # of the sideline's expected length (crop px)
    min_votes: int = 15
    max_lines: int = 60  # strongest lines kept from the accumulator
    max_from_vertical_deg: float = 45.0  # the paper's rule (angle_rule "paper")
    # "geometry": candidates gated and the pair chosen by vision.selection (the angle follows the
    # prior sides, up to select.max_from_vertical_deg); "paper": |theta| <= max_from_vertical_deg and,
    # on each side, the lines near the prior merged (the paper's method, for reproducing it)
    angle_rule: str = "geometry"
    select: SelectionConfig = field(default_factory=SelectionConfig)
    merge_px: float = 2.0  # geometry rule: lines this close (and merge_deg) to the chosen one are merged
    merge_frac: float = 0.04  # of the width at the reference row, if more than merge_px
    merge_deg: float = 2.0
    gate_frac: float = 0.12  # of the runway's width at the middle row: distance gate to the prior
    gate_min_px: float = 4.0
    gate_deg: float = 6.0
    refine_band_px: float = 2.0  # crop px either side of the merged line; 0 disables the fit
    refine_min_points: int = 12
    refine_outermost: bool = False  # fit only the outermost edge pixel per row (see refine_line)
    # step 7: each line refitted to the grey-level gradient within subpixel_band_px (crop px) of it,
    # weighted by the gradient across it (vision.subpixel); False: the edge-pixel fit of step 6 stands
    subpixel: bool = False  # off by default: not a win on every side-striped runway (see vision.subpixel)
    subpixel_band_px: float = 3.0
    subpixel_iterations: int = 3
    # the refit is refused when it moves the line more than this (frame px) at either end of its
    # rows: it corrects the edge map's whole-pixel quantisation, a larger move followed another edge
    subpixel_max_move_px: float = 0.5

    def __post_init__(self) -> None:
        if not 0 < self.max_from_vertical_deg <= 90:
            raise ValueError(f"max_from_vertical_deg must be in (0, 90], got {self.max_from_vertical_deg}")
        if self.rho_px <= 0 or self.theta_deg <= 0:
            raise ValueError("rho_px and theta_deg must be > 0")
        if self.subpixel_band_px <= 0 or self.subpixel_iterations < 1:
            raise ValueError(f"subpixel_band_px must be > 0 and subpixel_iterations >= 1, got "
                             f"{self.subpixel_band_px} and {self.subpixel_iterations}")
        if not self.subpixel_max_move_px > 0:
            raise ValueError(f"subpixel_max_move_px must be > 0, got {self.subpixel_max_move_px}")
        if self.angle_rule not in ("geometry", "paper"):
            raise ValueError(f"angle_rule must be 'geometry' or 'paper', got {self.angle_rule!r}")


@dataclass(frozen=True)
class SidelineMeasurement:
    """This frame's merged sidelines (None where a side had no line) and every kept Hough line."""

    left: Line | None
    right: Line | None
    lines: tuple[HoughLine, ...]
    v_ref: float


def candidate_limit_deg(cfg: LinesConfig) -> float:
    """The largest angle from vertical a sideline candidate can have under ``cfg``'s angle rule."""
    return cfg.select.max_from_vertical_deg if cfg.angle_rule == "geometry" else cfg.max_from_vertical_deg


def hough_lines(edges: np.ndarray, threshold: int, cfg: LinesConfig,
                pixels: tuple[np.ndarray, np.ndarray] | None = None) -> list[tuple[float, float, int]]:
    """``(rho, theta, votes)`` of the ``cfg.max_lines`` strongest lines in a ``(h, w)`` uint8 edge map
    (OpenCV convention, crop pixels) within :func:`candidate_limit_deg` of vertical, strongest first
    (``cv2.HoughLinesWithAccumulator``'s lines, from :mod:`vision.hough`). ``pixels``:
    ``np.nonzero(edges)`` when the caller has it.

    Lines no angle rule accepts are dropped before the strongest are kept. Close to the threshold
    a crop holds many near-horizontal edges (threshold bar and markings, the runway's end, the
    horizon, approach-light bars): 190 m out in 1.2 km fog (EGFD 05) they filled the 60 places and
    the right sideline, 30 degrees from vertical, had none, frame after frame, until the decision
    (mean confidence 0.56 against 0.68 with them dropped first)."""
    out = hough_lines_with_accumulator(edges, cfg.rho_px, math.radians(cfg.theta_deg), int(threshold), pixels)
    if out is None or len(out) == 0:
        return []
    arr = out.reshape(-1, 3)
    th = arr[:, 1].astype(np.float64)  # OpenCV's [0, pi): from vertical is min(theta, pi - theta)
    arr = arr[np.minimum(th, math.pi - th) <= math.radians(candidate_limit_deg(cfg)) + 1e-9]
    arr = arr[np.argsort(-arr[:, 2], kind="stable")][: cfg.max_lines]
    return [(float(r), float(t), int(v)) for r, t, v in arr]


def side_of(line: Line, near: np.ndarray, far: np.ndarray, v_ref: float) -> int:
    """+1 if ``line`` crosses row ``v_ref`` right of the centre line ``near -> far``, -1 if left."""
    return _side_at(line.u_at(v_ref), near, far, v_ref)


def _side_at(u: float, near: np.ndarray, far: np.ndarray, v_ref: float) -> int:
    """:func:`side_of` for a line crossing row ``v_ref`` at ``u`` (floats, no arrays: it runs for every
    Hough line)."""
    n0, n1 = float(near[0]), float(near[1])
    c0, c1 = float(far[0]) - n0, float(far[1]) - n1
    cross = c0 * (v_ref - n1) - c1 * (u - n0)  # image axes: v down, so positive is to the right of c
    return 1 if cross > 0 else -1


def merge_lines(lines: list[tuple[Line, float]], v_ref: float) -> Line | None:
    """Vote-weighted mean of lines through their crossing of row ``v_ref`` and their angle."""
    if not lines:
        return None
    w = np.array([max(wt, 1e-9) for _, wt in lines])
    u = np.array([ln.u_at(v_ref) for ln, _ in lines])
    th = np.array([ln.theta for ln, _ in lines])
    u_m = float(np.sum(w * u) / w.sum())
    th_m = float(np.sum(w * th) / w.sum())
    p0 = np.array([u_m, v_ref])
    p1 = p0 + np.array([math.sin(th_m), -math.cos(th_m)])
    return line_from_points(p0, p1)


def refine_line(edges: np.ndarray, crop: Crop, line: Line, band_px: float, min_points: int,
                outward: float = 0.0, pixels: tuple[np.ndarray, np.ndarray] | None = None) -> Line:
    """Huber fit to the edge pixels of ``edges`` (crop) within ``band_px`` of ``line`` (frame);
    ``line`` itself when too few pixels support it.

    With ``outward`` = +1 or -1 (the side of the line, along its normal, away from the runway),
    only the outermost band pixel of each row is fitted: a painted side stripe gives two edges
    (grass/paint and paint/asphalt) that part near the camera, and the runway edge is the outer one.
    ``pixels``: ``np.nonzero(edges)`` when the caller has it (both sides share one edge map).
    """
    n = line.normal
    r_crop = (line.r - crop.origin[0] * n[0] - crop.origin[1] * n[1]) * crop.scale
    vs, us = np.nonzero(edges) if pixels is None else pixels
    if us.size < min_points:
        return line
    d = us * n[0] + vs * n[1] - r_crop
    sel = np.abs(d) <= band_px
    if int(sel.sum()) < min_points:
        return line
    us, vs, d = us[sel], vs[sel], d[sel]
    if outward:
        rows = np.rint(vs)  # sub-pixel points (``pixels`` of undistorted edges) grouped by their pixel row
        order = np.lexsort((-outward * d, rows))  # by row, outermost first within a row
        first = np.ones(order.size, bool)
        first[1:] = rows[order][1:] != rows[order][:-1]
        keep = order[first]
        us, vs = us[keep], vs[keep]
        if us.size < min_points:
            return line
    pts = np.stack([us, vs], axis=1).astype(np.float32)
    vx, vy, x0, y0 = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01).reshape(4)
    fit = line_from_points(np.array([x0, y0]), np.array([x0 + vx, y0 + vy]))
    return line_to_frame(fit, crop.origin, crop.scale)


def visible_length(p0: np.ndarray, p1: np.ndarray, width: float, height: float) -> float:
    """Length of the segment ``p0 -> p1`` inside the box ``[0, width] x [0, height]`` (Liang-Barsky)."""
    p0 = np.asarray(p0, dtype=np.float64)
    d = np.asarray(p1, dtype=np.float64) - p0
    t0, t1 = 0.0, 1.0
    for pk, qk in ((-d[0], p0[0]), (d[0], width - p0[0]), (-d[1], p0[1]), (d[1], height - p0[1])):
        if abs(pk) < 1e-12:
            if qk < 0:
                return 0.0
        elif pk < 0:
            t0 = max(t0, qk / pk)
        else:
            t1 = min(t1, qk / pk)
    return float(max(0.0, t1 - t0) * math.hypot(d[0], d[1]))


def _polygon_sides(roi: Roi) -> tuple[Line, Line]:
    p = roi.polygon
    return line_from_points(p[0], p[3]), line_from_points(p[1], p[2])


def is_box(polygon: np.ndarray) -> bool:
    """The polygon is an axis-aligned box: its sides are vertical, so they are no sideline prior."""
    p = np.asarray(polygon, dtype=np.float64)
    return bool(abs(p[0, 0] - p[3, 0]) < 1e-6 and abs(p[1, 0] - p[2, 0]) < 1e-6)


def find_sidelines(
    edges: np.ndarray,
    crop: Crop,
    roi: Roi,
    cfg: LinesConfig,
    prior_left: Line | None = None,
    prior_right: Line | None = None,
    expect: Expectation | None = None,
    points: tuple[np.ndarray, np.ndarray] | None = None,
) -> SidelineMeasurement:
    """Measure both sidelines in a RoI edge map.

    Args:
        edges: ``(h, w)`` uint8 edge map of ``crop``.
        crop: the crop the edges come from (origin and scale back to the frame).
        roi: the RoI (full-frame polygon) giving the centre line and the fallback priors.
        prior_left, prior_right: expected sidelines (e.g. the Kalman prediction); the polygon's
            sides are used where None (unless the polygon is an axis-aligned box).
        expect: what telemetry and the runway data say (horizon, height, width), for the
            geometry rule; the priors are filled in here.
        points: ``(v, u)`` float crop coordinates of the edge points the refinement fits, when
            they are known more finely than ``edges``' whole pixels (edge points carried through
            a lens's undistortion); None: ``np.nonzero(edges)``. Hough always votes on ``edges``.
    """
    if cfg.angle_rule == "geometry":
        return _find_by_geometry(edges, crop, roi, cfg, prior_left, prior_right, expect or Expectation(), points)
    return _find_paper(edges, crop, roi, cfg, prior_left, prior_right, points)


def _threshold(edges: np.ndarray, crop: Crop, cfg: LinesConfig) -> int:
    poly_c = crop.polygon
    expected_len = visible_length((poly_c[0] + poly_c[1]) / 2, (poly_c[2] + poly_c[3]) / 2,
                                  edges.shape[1], edges.shape[0])
    return max(cfg.min_votes, int(cfg.votes_frac * expected_len))


def _refine_all(merged: dict[int, Line | None], edges: np.ndarray, crop: Crop, cfg: LinesConfig,
                near: np.ndarray, far: np.ndarray, pixels: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """``pixels``: ``np.nonzero(edges)`` when the caller has it (else found once for both sides)."""
    if cfg.refine_band_px <= 0:
        return
    for k, m in merged.items():
        if m is None:
            continue
        # outward along the normal: the side of the line the RoI centre is not on
        out = 0.0
        if cfg.refine_outermost:
            centre = (near + far) / 2
            out = -float(np.sign(m.distance(centre)))
        if pixels is None:
            pixels = np.nonzero(edges)
        merged[k] = refine_line(edges, crop, m, cfg.refine_band_px, cfg.refine_min_points, out, pixels)


def _subpixel_all(merged: dict[int, Line | None], crop: Crop, cfg: LinesConfig) -> None:
    """Step 7 on both lines, on the crop rows between the polygon's near and far edges where the
    two lines (when both are known) are far enough apart that one's band cannot hold the other."""
    if not cfg.subpixel or all(m is None for m in merged.values()):
        return
    poly = crop.polygon
    v_lo = float(min(poly[2, 1], poly[3, 1]))
    v_hi = float(max(poly[0, 1], poly[1, 1]))
    left, right = merged[-1], merged[1]
    if left is not None and right is not None:
        # crop rows where the gap is wide enough: the gap is linear in v, so solve for its threshold
        def gap(v: float) -> float:
            vf = v / crop.scale + crop.origin[1]
            return (right.u_at(vf) - left.u_at(vf)) * crop.scale

        need = 2.0 * cfg.subpixel_band_px + 2.0
        g_lo, g_hi = gap(v_lo), gap(v_hi)
        if math.isfinite(g_lo) and math.isfinite(g_hi) and abs(g_hi - g_lo) > 1e-9:
            v_need = v_lo + (need - g_lo) * (v_hi - v_lo) / (g_hi - g_lo)
            if g_hi > g_lo:
                v_lo = max(v_lo, v_need)
            else:
                v_hi = min(v_hi, v_need)
    grad = across_gradient(crop.image)
    for k, m in merged.items():
        if m is not None:
            merged[k] = refit_line(grad, crop, m, cfg.subpixel_band_px, v_lo, v_hi, float(k),
                                   cfg.subpixel_iterations, cfg.refine_min_points,
                                   max_move_px=cfg.subpixel_max_move_px)


def _width_at(polygon: np.ndarray, v: float) -> float | None:
    """Width (px) of the convex ``polygon`` on image row ``v``, or None if the row misses it."""
    us = []
    for (u0, v0), (u1, v1) in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        if (v0 - v) * (v1 - v) <= 0 and v0 != v1:
            us.append(u0 + (v - v0) * (u1 - u0) / (v1 - v0))
    return float(max(us) - min(us)) if len(us) >= 2 else None


def _find_by_geometry(edges: np.ndarray, crop: Crop, roi: Roi, cfg: LinesConfig, prior_left: Line | None,
                      prior_right: Line | None, expect: Expectation,
                      points: tuple[np.ndarray, np.ndarray] | None = None) -> SidelineMeasurement:
    """Candidates gated by the expected geometry, the pair chosen by :func:`vision.selection.choose_pair`,
    the lines within ``merge_*`` of each chosen one merged, then refined."""
    thr = _threshold(edges, crop, cfg)
    near, far = roi.centre_line
    v_ref = float((near[1] + far[1]) / 2)
    from_prediction = prior_left is not None or prior_right is not None
    if not is_box(roi.polygon):
        pl, pr = _polygon_sides(roi)
        prior_left, prior_right = prior_left or pl, prior_right or pr
    prior = {-1: prior_left, 1: prior_right}
    width_px = None
    vp = None
    if prior_left is not None and prior_right is not None:
        width_px = prior_right.u_at(v_ref) - prior_left.u_at(v_ref)
        roi_w = _width_at(roi.polygon, v_ref)
        # a box RoI (a tracker's) is wider than the runway it holds; a quadrilateral is the runway's outline
        frac = cfg.select.min_prior_width_frac * (0.5 if is_box(roi.polygon) else 1.0)
        collapsed = roi_w is not None and width_px < frac * roi_w
        width_px = width_px if math.isfinite(width_px) and width_px > 0 and not collapsed else None
        vp = None if collapsed else intersect(prior_left, prior_right)
        if vp is not None and not vp[1] < v_ref:
            vp = None  # parallel or diverging priors say nothing of the vanishing point
    ex = replace(expect, prior_left=prior_left, prior_right=prior_right, from_prediction=from_prediction,
                 vanishing_point=vp, width_px=width_px)
    kept: list[tuple[Line, int, int, float]] = []  # line, votes, side, u on the reference row
    cands: dict[int, list[tuple[Line, float]]] = {-1: [], 1: []}
    pixels = np.nonzero(edges)  # the edge pixels, for the Hough transform and the refinement
    for rho, theta, votes in hough_lines(edges, thr, cfg, pixels):
        line = line_to_frame(Line.canonical(rho, theta), crop.origin, crop.scale)
        u = line.u_at(v_ref)
        s = _side_at(u, near, far, v_ref)
        if gate_candidate(line, prior[s], v_ref, width_px, cfg.select) is not None:
            continue
        cands[s].append((line, float(votes)))
        kept.append((line, votes, s, u))
    v_near = float((roi.polygon[0, 1] + roi.polygon[1, 1]) / 2)
    v_far = float((roi.polygon[2, 1] + roi.polygon[3, 1]) / 2)
    choice = choose_pair(cands[-1], cands[1], crop, v_ref, v_near, v_far, ex, cfg.select)
    chosen = {-1: choice.left, 1: choice.right}
    merged: dict[int, Line | None] = {-1: None, 1: None}
    w = width_px or 0.0
    if choice.left is not None and choice.right is not None:
        w = choice.right.u_at(v_ref) - choice.left.u_at(v_ref)
    tol_px = max(cfg.merge_px, cfg.merge_frac * w)
    labelled = []
    u_chosen = {k: None if c is None else c.u_at(v_ref) for k, c in chosen.items()}
    tol_th = math.radians(cfg.merge_deg)
    for line, votes, s, u in kept:
        c = chosen[s]
        ok = c is not None and abs(u - u_chosen[s]) <= tol_px and abs(line.theta - c.theta) <= tol_th
        labelled.append(HoughLine(line, votes, s if ok else 0))
    for s in (-1, 1):
        group = [(hl.line, float(hl.votes)) for hl in labelled if hl.side == s]
        merged[s] = merge_lines(group, v_ref) if group else chosen[s]
    _refine_all(merged, edges, crop, cfg, near, far, pixels if points is None else points)
    _subpixel_all(merged, crop, cfg)
    return SidelineMeasurement(merged[-1], merged[1], tuple(labelled), v_ref)


def _find_paper(edges: np.ndarray, crop: Crop, roi: Roi, cfg: LinesConfig, prior_left: Line | None,
                prior_right: Line | None, points: tuple[np.ndarray, np.ndarray] | None = None
                ) -> SidelineMeasurement:
    """The paper's rule: near-vertical lines, each side's lines near its prior merged, refined."""
    thr = _threshold(edges, crop, cfg)
    near, far = roi.centre_line
    v_ref = float((near[1] + far[1]) / 2)
    pl, pr = _polygon_sides(roi)
    prior = {-1: prior_left or pl, 1: prior_right or pr}
    half_width = abs(prior[1].u_at(v_ref) - prior[-1].u_at(v_ref)) / 2
    gate_px = max(cfg.gate_min_px, cfg.gate_frac * 2 * half_width)
    max_th = math.radians(cfg.max_from_vertical_deg)
    kept: list[HoughLine] = []
    sides: dict[int, list[tuple[Line, float]]] = {-1: [], 1: []}
    for rho, theta, votes in hough_lines(edges, thr, cfg):
        line = line_to_frame(Line.canonical(rho, theta), crop.origin, crop.scale)
        if abs(line.theta) > max_th:
            continue
        s = side_of(line, near, far, v_ref)
        ref = prior[s]
        du = abs(line.u_at(v_ref) - ref.u_at(v_ref))
        dth = abs(line.theta - ref.theta)
        ok = du <= gate_px and dth <= math.radians(cfg.gate_deg)
        kept.append(HoughLine(line, votes, s if ok else 0))
        if ok:
            sides[s].append((line, float(votes)))
    merged = {k: merge_lines(v, v_ref) for k, v in sides.items()}
    _refine_all(merged, edges, crop, cfg, near, far, points)
    _subpixel_all(merged, crop, cfg)
    return SidelineMeasurement(merged[-1], merged[1], tuple(kept), v_ref)
