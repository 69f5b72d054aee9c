"""Scoring a run against its ground truth: the paper's sideline accuracy and F1, and more.

Pure functions on plain tables. A table is a mapping of column name to a sequence (a dict of
lists as ``FrameRecorder.truth_table()`` gives it, a dict of numpy arrays, a pandas DataFrame or a
pyarrow Table); missing values may be None or NaN. Two tables go in:

* the **detections** table: one row per processed frame, the columns of
  ``vision.types.Detection.as_record()`` (``frame_index``, ``status``, ``left_r_px``,
  ``left_theta_rad``, ``right_*``, ``measured_left_*``, ``lateral_offset_m``,
  ``heading_error_deg``, ``ms_<stage>`` ...);
* the **truth** table: ``sitl.bridges.frames.TRUTH_COLUMNS`` (``frame``, ``time_s``, the sideline and
  centreline segments ``<seg>_u0/_v0/_u1/_v1`` clipped to the image, ``visible_fraction``,
  ``cross_track_m`` ...).

They are joined on the camera frame number: the detections' ``frame`` column when it has one
(the pipeline's own ``frame_index`` counts only the frames it processed, plus "no frame" steps while
the video is lost), else ``frame_index`` = truth ``frame``. Every truth frame is scored; a
truth frame without a detection row is a frame where nothing was predicted; detection rows without
a truth frame are not scored (counted in ``unscored_detections``).

The success rule for one predicted sideline (the paper's Eq. 11, made usable on real numbers).
The paper counts a prediction as successful when it is on the same side as the ground-truth
sideline (sign of a cross product) and the ground-truth line lies on the predicted segment
(cross product exactly zero). Here a predicted sideline (line ``(r, theta)``) of side S in a frame
is **correct** when all of these hold:

1. the ground truth of side S is in view (its segment, clipped to the image, is finite);
2. **side**: with the ground-truth runway axis ``c0 -> c1`` (the centreline segment, or the mean of
   the two sideline segments when the centreline is not in view), the sign of
   ``cross(c1 - c0, p - c0)`` for ``p`` the point of the predicted line nearest the ground-truth
   sideline's midpoint equals the sign for that midpoint itself (not evaluable without an axis:
   then this test passes);
3. **position**: both ground-truth endpoints are within ``tau`` pixels (perpendicular distance)
   of the predicted line, ``tau = Tolerance.px`` if given, else ``Tolerance.diag_frac`` times the
   image diagonal (1 % by default: 14.7 px at 1280x720);
4. **angle**: the angle between the predicted line and the ground-truth segment is at most
   ``Tolerance.angle_deg`` (3 degrees by default; not tested on segments shorter than 2 px).

A distorted lens: a detection row with ``undistorted`` true (the pipeline fitted its lines in the
undistorted image, the pinhole image with the same K, ``vision.lens``) is scored by the same rule
against the truth drawn in that image (the truth table's ``<seg>_und_*`` columns: the sidelines,
and the centreline for the side test's axis); ``tau`` is then in pixels of the undistorted image
(the same K, so the same scale at the image centre; a wide lens's undistorted image is stretched
towards its edge). Other rows (``undistorted`` absent, false or missing) are scored against the
segments in the camera's own image, as they always were.

Accuracy (the paper's Eq. 12) = correct predictions / all predictions x 100, where a prediction
is every non-empty predicted sideline on a scored frame (on frames without that ground truth it
is simply wrong). F1 = 2 Nc / (Ng + Nt) over sideline segments: Ng ground-truth sideline
segments in view, Nt predicted sidelines, Nc correct pairs. Matching rule: per frame the left
prediction is paired only with the left ground truth and the right with the right (at most one
each, so the pairing is one to one); a pair is correct under the rule above.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "FOUND_STATUSES",
    "SIDES",
    "Tolerance",
    "as_columns",
    "f1_score",
    "flight_metrics",
    "frame_metrics",
    "image_diagonal_px",
    "scored_detections",
    "sideline_accuracy",
    "stage_latency",
    "true_heading_error_deg",
    "vision_metrics",
]

SIDES = ("left", "right")
FOUND_STATUSES = ("detecting", "tracking")
Table = Mapping[str, Any]


@dataclass(frozen=True)
class Tolerance:
    """How close a predicted sideline must be to count as correct (see the module docstring).

    px: perpendicular distance of each ground-truth endpoint from the predicted line, in pixels;
    None: ``diag_frac`` of the image diagonal. angle_deg: angle between the two lines.
    """

    px: float | None = None
    diag_frac: float = 0.01
    angle_deg: float = 3.0

    def __post_init__(self) -> None:
        if self.px is not None and not (math.isfinite(self.px) and self.px > 0):
            raise ValueError(f"Tolerance.px must be a positive number or None, got {self.px}")
        if not (math.isfinite(self.diag_frac) and 0 < self.diag_frac < 1):
            raise ValueError(f"Tolerance.diag_frac must be in (0, 1), got {self.diag_frac}")
        if not (math.isfinite(self.angle_deg) and 0 < self.angle_deg <= 90):
            raise ValueError(f"Tolerance.angle_deg must be in (0, 90], got {self.angle_deg}")

    def pixels(self, width_px: int, height_px: int) -> float:
        return float(self.px) if self.px is not None else self.diag_frac * image_diagonal_px(width_px, height_px)

    def describe(self, width_px: int, height_px: int) -> dict[str, float]:
        d = image_diagonal_px(width_px, height_px)
        tau = self.pixels(width_px, height_px)
        return {"tau_px": round(tau, 3), "tau_diag_frac": round(tau / d, 5), "angle_deg": self.angle_deg,
                "diagonal_px": round(d, 3)}


def image_diagonal_px(width_px: int, height_px: int) -> float:
    if width_px <= 0 or height_px <= 0:
        raise ValueError(f"image size must be positive, got {width_px}x{height_px}")
    return math.hypot(width_px, height_px)


# Tables ---------------------------------------------------------------------------------------


def as_columns(table: Any) -> dict[str, np.ndarray]:
    """A table (dict of columns, pandas DataFrame, pyarrow Table) as a dict of numpy arrays."""
    if hasattr(table, "to_pydict"):  # pyarrow
        table = table.to_pydict()
    elif hasattr(table, "columns") and hasattr(table, "__getitem__") and not isinstance(table, Mapping):
        table = {str(c): table[c].to_numpy() for c in table.columns}  # pandas
    if not isinstance(table, Mapping):
        raise TypeError(f"expected a table (dict of columns, DataFrame or pyarrow Table), got {type(table).__name__}")
    out = {str(k): np.asarray(list(v) if not isinstance(v, np.ndarray) else v) for k, v in table.items()}
    lengths = {len(v) for v in out.values()}
    if len(lengths) > 1:
        raise ValueError(f"table columns differ in length: {sorted(lengths)}")
    return out


def _num(values: Any) -> np.ndarray:
    """Numbers as float64, None/non-numbers -> NaN."""
    arr = np.asarray(values)
    if arr.dtype.kind in "fiub":
        return arr.astype(np.float64)
    return np.array([float(v) if isinstance(v, int | float | np.number) and v is not None else math.nan
                     for v in arr], dtype=np.float64)


def _require(cols: Mapping[str, np.ndarray], names: Sequence[str], what: str) -> None:
    missing = [n for n in names if n not in cols]
    if missing:
        raise ValueError(f"{what} table lacks column(s) {', '.join(missing)}; has {', '.join(sorted(cols)) or 'none'}")


def _join(detections: Table, truth: Table) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], int]:
    """Truth columns, and detection columns reindexed to the truth frames (NaN/"" where absent).

    The key is the detections' ``frame`` column (the camera frame number, as the truth's) when it
    has one, else ``frame_index``; rows whose key is missing are not scored."""
    det, tru = as_columns(detections), as_columns(truth)
    _require(tru, ("frame",), "truth")
    n_det = len(next(iter(det.values()))) if det else 0
    key = "frame" if "frame" in det else "frame_index"
    if n_det:
        _require(det, (key,), "detections")
    frames = _num(tru["frame"]).astype(np.int64)
    raw = _num(det[key]) if n_det else np.zeros(0)
    keyed = np.flatnonzero(np.isfinite(raw))
    det_frames = raw[keyed].astype(np.int64)
    if len(np.unique(det_frames)) != len(det_frames):
        raise ValueError(f"detections table has repeated {key} values")
    pos = {int(f): int(i) for f, i in zip(det_frames, keyed, strict=True)}
    idx = np.array([pos.get(int(f), -1) for f in frames], dtype=np.int64)
    have = idx >= 0
    joined: dict[str, np.ndarray] = {}
    for name, col in det.items():
        if name in ("status", "note"):
            out = np.array([""] * len(frames), dtype=object)
            out[have] = [str(v) if v is not None else "" for v in col[idx[have]]]
        else:
            num = _num(col)
            out = np.full(len(frames), np.nan)
            out[have] = num[idx[have]]
        joined[name] = out
    joined["_has_row"] = have
    unscored = int(n_det - int(np.sum(have)))
    return tru, joined, unscored


def scored_detections(detections: Table, truth: Table) -> dict[str, np.ndarray]:
    """The detection columns joined to the truth frames: one row per truth frame (NaN, or "" for
    ``status``/``note``, where the frame has no detection row); rows without a camera frame dropped."""
    _, det, _ = _join(detections, truth)
    det.pop("_has_row")
    return det


def _segment(tru: Mapping[str, np.ndarray], seg: str) -> np.ndarray:
    """(N, 2, 2) segment ends from ``<seg>_u0/_v0/_u1/_v1`` (NaN where not in view)."""
    n = len(tru["frame"])
    cols = [f"{seg}_{e}" for e in ("u0", "v0", "u1", "v1")]
    if not all(c in tru for c in cols):
        return np.full((n, 2, 2), np.nan)
    return np.stack([_num(tru[c]) for c in cols], axis=1).reshape(n, 2, 2)


def _truth_segment(tru: Mapping[str, np.ndarray], seg: str, undistorted: np.ndarray) -> np.ndarray:
    """(N, 2, 2) truth segment per frame: in the camera's image, or in its undistorted image
    (``<seg>_und_*``) on the rows flagged ``undistorted``. A row whose undistorted columns are NaN
    while the image's are finite is a pinhole lens's (its image is its undistorted image): the
    image's segment serves."""
    img = _segment(tru, seg)
    if not undistorted.any():
        return img
    cols = [f"{seg}_und_{e}" for e in ("u0", "v0", "u1", "v1")]
    if not all(c in tru for c in cols):
        raise ValueError(f"detections have lines in the undistorted image (column 'undistorted') but the truth "
                         f"table lacks {', '.join(cols)}: it was written before truth had undistorted segments; "
                         "re-run the scenario")
    und = _segment(tru, f"{seg}_und")
    und_missing = ~np.all(np.isfinite(und.reshape(len(und), 4)), axis=1)
    und[und_missing] = img[und_missing]
    return np.where(undistorted[:, None, None], und, img)


def _cross(d: np.ndarray, w: np.ndarray) -> np.ndarray:
    return d[..., 0] * w[..., 1] - d[..., 1] * w[..., 0]


# Per frame ------------------------------------------------------------------------------------


def frame_metrics(
    detections: Table, truth: Table, width_px: int, height_px: int, tol: Tolerance = Tolerance(), lines: str = ""
) -> dict[str, np.ndarray]:
    """One row per truth frame: what was predicted, how far from the truth, and whether it counts.

    ``lines``: "" scores the filtered sidelines (``left_*``), "measured_" the raw merged Hough
    lines of the frame. Returns columns ``frame``, ``time_s``, ``status`` ("" when the frame has no
    detection row), ``found`` (status detecting/tracking), ``runway_visible`` (visible_fraction > 0,
    or a sideline in view when that column is absent), ``false_detection`` (found while no runway is
    in view), ``undistorted`` (the row was scored in the undistorted image), and per side S:
    ``S_gt``, ``S_pred``, ``S_side_ok``, ``S_dist_px`` (mean distance of the two truth endpoints
    from the predicted line), ``S_max_dist_px``, ``S_angle_err_deg``,
    ``S_correct``; then ``cross_track_err_m`` (estimated lateral offset minus truth cross_track_m)
    and ``heading_err_deg`` (estimate minus truth, when the truth has ``heading_error_deg``, see
    :func:`true_heading_error_deg`).
    """
    tru, det, _ = _join(detections, truth)
    n = len(tru["frame"])
    tau = tol.pixels(width_px, height_px)
    out: dict[str, np.ndarray] = {
        "frame": _num(tru["frame"]).astype(np.int64),
        "time_s": _num(tru["time_s"]) if "time_s" in tru else np.full(n, np.nan),
        "status": det.get("status", np.array([""] * n, dtype=object)),
    }
    out["found"] = np.isin(out["status"].astype(str), FOUND_STATUSES)
    # A detection whose lines are in the undistorted image (``undistorted``: a distorted lens with
    # the pipeline undistorting its edges) is scored against the truth drawn there.
    und = np.nan_to_num(det.get("undistorted", np.zeros(n)), nan=0.0) > 0.5
    out["undistorted"] = und
    gt = {s: _truth_segment(tru, f"{s}_sideline", und) for s in SIDES}
    centre = _truth_segment(tru, "centreline", und)
    in_view = {s: np.all(np.isfinite(gt[s].reshape(n, 4)), axis=1) for s in SIDES}
    if "visible_fraction" in tru:
        out["runway_visible"] = np.nan_to_num(_num(tru["visible_fraction"])) > 0
    else:
        out["runway_visible"] = in_view["left"] | in_view["right"]
    out["false_detection"] = out["found"] & ~out["runway_visible"]

    # Runway axis for the side test: the centreline, else the mean of the two sidelines.
    axis = centre.copy()
    no_centre = ~np.all(np.isfinite(axis.reshape(n, 4)), axis=1)
    axis[no_centre] = (gt["left"][no_centre] + gt["right"][no_centre]) / 2
    axis_ok = np.all(np.isfinite(axis.reshape(n, 4)), axis=1)
    ad = axis[:, 1] - axis[:, 0]
    axis_ok &= np.hypot(ad[:, 0], ad[:, 1]) > 1e-9

    for s in SIDES:
        r = det.get(f"{lines}{s}_r_px", np.full(n, np.nan))
        th = det.get(f"{lines}{s}_theta_rad", np.full(n, np.nan))
        pred = np.isfinite(r) & np.isfinite(th)
        normal = np.stack([np.cos(th), np.sin(th)], axis=1)
        g = gt[s]
        dist = np.abs(np.einsum("nkj,nj->nk", g, normal) - r[:, None])  # (N, 2) endpoint distances
        seg_d = g[:, 1] - g[:, 0]
        seg_len = np.hypot(seg_d[:, 0], seg_d[:, 1])
        line_dir = np.stack([np.sin(th), -np.cos(th)], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosang = np.abs(np.einsum("nj,nj->n", seg_d, line_dir)) / seg_len
        angle = np.degrees(np.arccos(np.clip(cosang, 0.0, 1.0)))
        angle[seg_len < 2.0] = np.nan
        mid = g.mean(axis=1)
        foot = mid - (np.einsum("nj,nj->n", mid, normal) - r)[:, None] * normal  # nearest point on the line
        s_gt = np.sign(_cross(ad, mid - axis[:, 0]))
        s_pred = np.sign(_cross(ad, foot - axis[:, 0]))
        side_ok = np.where(axis_ok, (s_gt == s_pred) & (s_gt != 0), True)
        both = pred & in_view[s]
        with np.errstate(invalid="ignore"):
            correct = both & side_ok & np.all(dist <= tau, axis=1) & ~(angle > tol.angle_deg)
        out[f"{s}_gt"] = in_view[s]
        out[f"{s}_pred"] = pred
        out[f"{s}_side_ok"] = np.where(both, side_ok, False)
        out[f"{s}_dist_px"] = np.where(both, dist.mean(axis=1), np.nan)
        out[f"{s}_max_dist_px"] = np.where(both, dist.max(axis=1), np.nan)
        out[f"{s}_angle_err_deg"] = np.where(both, angle, np.nan)
        out[f"{s}_correct"] = correct

    est = det.get("lateral_offset_m", np.full(n, np.nan))
    true_ct = _num(tru["cross_track_m"]) if "cross_track_m" in tru else np.full(n, np.nan)
    out["cross_track_err_m"] = est - true_ct
    est_h = det.get("heading_error_deg", np.full(n, np.nan))
    true_h = _num(tru["heading_error_deg"]) if "heading_error_deg" in tru else np.full(n, np.nan)
    out["heading_err_deg"] = (est_h - true_h + 180.0) % 360.0 - 180.0
    return out


def sideline_accuracy(fm: Mapping[str, np.ndarray]) -> float | None:
    """The paper's accuracy (%): correct predicted sidelines / predicted sidelines x 100; None
    when nothing was predicted."""
    n_pred = sum(int(np.sum(fm[f"{s}_pred"])) for s in SIDES)
    n_ok = sum(int(np.sum(fm[f"{s}_correct"])) for s in SIDES)
    return None if n_pred == 0 else 100.0 * n_ok / n_pred


def f1_score(fm: Mapping[str, np.ndarray]) -> float | None:
    """F1 = 2 Nc / (Ng + Nt) over sideline segments (side-by-side matching); None when there is
    neither a truth nor a predicted segment."""
    ng = sum(int(np.sum(fm[f"{s}_gt"])) for s in SIDES)
    nt = sum(int(np.sum(fm[f"{s}_pred"])) for s in SIDES)
    nc = sum(int(np.sum(fm[f"{s}_correct"])) for s in SIDES)
    return None if ng + nt == 0 else 2.0 * nc / (ng + nt)


# Per run --------------------------------------------------------------------------------------


def stage_latency(detections: Table) -> dict[str, dict[str, float]]:
    """Per pipeline stage (the ``ms_<stage>`` columns from ``timings_ms``): median and 95th
    percentile in ms over the frames that ran the stage, and how many did."""
    cols = as_columns(detections)
    out: dict[str, dict[str, float]] = {}
    for name in sorted(c for c in cols if c.startswith("ms_")):
        v = _num(cols[name])
        v = v[np.isfinite(v)]
        if v.size:
            out[name[3:]] = {"median_ms": float(np.median(v)), "p95_ms": float(np.percentile(v, 95)),
                             "n": int(v.size)}
    return out


def true_heading_error_deg(truth_time_s: Sequence[float], trajectory: Table, runway_heading_deg: float) -> np.ndarray:
    """The true heading error at each frame time: the aircraft's heading (the trajectory's
    ``heading_deg``, interpolated at ``truth_time_s``) minus the runway heading, wrapped to
    [-180, 180); positive pointing right of the runway (as ``Detection.heading_error_deg``). The
    camera looks along the body x axis (no yaw in the mount)."""
    traj = as_columns(trajectory)
    _require(traj, ("time_s", "heading_deg"), "trajectory")
    t, hdg = _num(traj["time_s"]), np.unwrap(np.radians(_num(traj["heading_deg"])))
    h = np.degrees(np.interp(_num(np.asarray(truth_time_s)), t, hdg))
    return (h - runway_heading_deg + 180.0) % 360.0 - 180.0


def _stats(values: np.ndarray, absolute: bool = False) -> dict[str, float | None]:
    v = values[np.isfinite(values)]
    if absolute:
        v = np.abs(v)
    if not v.size:
        return {"median": None, "mean": None, "rms": None, "max_abs": None, "n": 0}
    return {"median": float(np.median(v)), "mean": float(np.mean(v)), "rms": float(np.sqrt(np.mean(v * v))),
            "max_abs": float(np.max(np.abs(v))), "n": int(v.size)}


def vision_metrics(
    detections: Table, truth: Table, width_px: int, height_px: int, tol: Tolerance = Tolerance(), lines: str = ""
) -> dict[str, Any]:
    """One run's vision scores (JSON-ready): accuracy_pct and f1 (the paper's), per-side angle
    and endpoint errors, detection rate over frames with the runway in view, false detections on
    frames without it, time to first detection, cross-track and heading errors, stage latency."""
    fm = frame_metrics(detections, truth, width_px, height_px, tol, lines)
    _, _, unscored = _join(detections, truth)
    vis, found = fm["runway_visible"], fm["found"]
    t = fm["time_s"]
    first_vis = np.flatnonzero(vis)
    first_found = np.flatnonzero(found & vis)
    t_first = float(t[first_found[0]]) if first_found.size else None
    ttfd = (t_first - float(t[first_vis[0]])) if (first_found.size and first_vis.size) else None
    per_side = {
        s: {
            "predictions": int(np.sum(fm[f"{s}_pred"])), "truths": int(np.sum(fm[f"{s}_gt"])),
            "correct": int(np.sum(fm[f"{s}_correct"])),
            "wrong_side": int(np.sum(fm[f"{s}_pred"] & fm[f"{s}_gt"] & ~fm[f"{s}_side_ok"])),
            "angle_err_deg": _stats(fm[f"{s}_angle_err_deg"]),
            "endpoint_dist_px": _stats(fm[f"{s}_dist_px"]),
        }
        for s in SIDES
    }
    n_pred = sum(p["predictions"] for p in per_side.values())
    no_rwy = ~vis
    return {
        "frames": int(len(vis)),
        "frames_with_detection_row": int(len(vis) - np.sum(fm["status"] == "")),
        "unscored_detections": unscored,
        "tolerance": tol.describe(width_px, height_px),
        "lines": lines or "filtered",
        "accuracy_pct": sideline_accuracy(fm),
        "f1": f1_score(fm),
        "predictions": n_pred,
        "correct": sum(p["correct"] for p in per_side.values()),
        "truth_segments": sum(p["truths"] for p in per_side.values()),
        "sides": per_side,
        "frames_runway_visible": int(np.sum(vis)),
        "detection_rate": float(np.mean(found[vis])) if vis.any() else None,
        "frames_no_runway": int(np.sum(no_rwy)),
        "false_detections": int(np.sum(fm["false_detection"])),
        "false_sidelines": int(sum(np.sum(fm[f"{s}_pred"] & no_rwy) for s in SIDES)),
        "first_detection_time_s": t_first,
        "time_to_first_detection_s": ttfd,
        "cross_track_err_m": _stats(fm["cross_track_err_m"]),
        "heading_err_deg": _stats(fm["heading_err_deg"]),
        "latency_ms": stage_latency(scored_detections(detections, truth)),  # camera frames only
        "by_distance": _by_distance_of(fm, truth),
    }


def _by_distance_of(fm: Mapping[str, np.ndarray], truth: Table) -> list[dict[str, Any]] | None:
    """:func:`by_distance` with each frame's ``along_track_distance_m`` from the truth table (None
    when it has none)."""
    tru = as_columns(truth)
    if "along_track_distance_m" not in tru or "frame" not in tru:
        return None
    along = dict(zip(_num(tru["frame"]).tolist(), _num(tru["along_track_distance_m"]).tolist(), strict=True))
    return by_distance(fm, np.array([along.get(f, np.nan) for f in _num(fm["frame"]).tolist()]))


# Along-track band edges (m before the threshold) of :func:`by_distance`; below the first: past it.
DISTANCE_BANDS_M = (0.0, 300.0, 600.0, 900.0, 1200.0, 1600.0)


def band_labels(edges: Sequence[float] = DISTANCE_BANDS_M) -> list[str]:
    """The bands' names, nearest first: "past the threshold", "0-300 m", ..., "1600 m +"."""
    return (["past the threshold"] + [f"{a:g}-{b:g} m" for a, b in zip(edges[:-1], edges[1:], strict=True)]
            + [f"{edges[-1]:g} m +"])


def by_distance(fm: Mapping[str, np.ndarray], along_m: np.ndarray,
                edges: Sequence[float] = DISTANCE_BANDS_M) -> list[dict[str, Any]]:
    """Per along-track band of the frames (``along_m``: each frame's distance before the threshold,
    NaN unknown): the true sidelines, the predicted ones and the correct ones, so where in an
    approach the sidelines are lost can be read (counts, to be pooled over runs)."""
    along = np.asarray(along_m, np.float64)
    band = np.digitize(along, edges)  # 0: past the threshold ... len(edges): beyond the last edge
    out = []
    for k, label in enumerate(band_labels(edges)):
        sel = (band == k) & np.isfinite(along)
        out.append({"band": label, "frames": int(sel.sum()),
                    "truths": int(sum(np.sum(fm[f"{s}_gt"][sel]) for s in SIDES)),
                    "predictions": int(sum(np.sum(fm[f"{s}_pred"][sel]) for s in SIDES)),
                    "correct": int(sum(np.sum(fm[f"{s}_correct"][sel]) for s in SIDES))})
    return out


def flight_metrics(result: Mapping[str, Any]) -> dict[str, Any]:
    """A run's outcome from its ``result.json`` (the runner's layout): touchdown point and sink
    rate, the decision (landed / go-around / ...), whether the expectation held, what failed."""
    td = result.get("touchdown") or {}
    ga = result.get("go_around")
    criteria = result.get("criteria") or []
    vision = result.get("vision") if isinstance(result.get("vision"), Mapping) else {}
    vision_decision = vision.get("decision", result.get("decision"))
    if isinstance(vision_decision, Mapping):
        vision_decision = vision_decision.get("action")
    return {
        "outcome": result.get("outcome"),
        "decision": "go-around" if ga else ("land" if result.get("outcome") == "landed" else result.get("outcome")),
        "vision_decision": vision_decision,
        "go_around_height_m": ga.get("height_m") if isinstance(ga, Mapping) else None,
        "touchdown_along_m": td.get("along_track_m"),
        "touchdown_cross_m": td.get("cross_track_m"),
        "sink_rate_m_s": td.get("sink_rate_m_s"),
        "in_touchdown_zone": td.get("in_touchdown_zone"),
        "passed": bool(result.get("passed")),
        "failed_criteria": [c.get("name") for c in criteria if not c.get("passed")],
        "error": (result.get("error") or {}).get("message") if isinstance(result.get("error"), Mapping)
        else result.get("error"),
    }
