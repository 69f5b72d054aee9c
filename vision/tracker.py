"""CSRT tracking of the runway box between re-detections.

OpenCV 5.1 exposes CSRT as ``cv2.TrackerCSRT.create(params)`` with ``cv2.TrackerCSRT_Params``
(HOG + colour-names features, spatial reliability mask, 33 scales by default); ``init(img, box)``
and ``update(img) -> (ok, box)``. CSRT's cost grows with the frame and its template, so it runs on
a copy of the frame downscaled by ``TrackerConfig.scale`` (the runway box keeps enough pixels).

The scale is raised, up to 1, for a small box (``TrackerConfig.min_box_area_px``). CSRT takes its
HOG cell from the box's area (1 px below 400 px², up to 4 px from 1,200 px²) and leaves a template
under its ``template_size`` unscaled, so a small box at a reduced scale has it work on large feature
maps of awkward DFT sizes: 13-55 ms an update for a runway 20 px wide at scale 0.5 on one core,
against 4-7 ms at full scale (see ``TrackerConfig.min_box_area_px``).

CSRT follows a box, not a quadrilateral: the runway polygon found at re-detection is carried
along by the affine map (shift and per-axis scale) from the box at re-detection to the tracked
box. The next re-detection corrects the accumulated shape error.

CSRT follows texture, not the runway: close to the threshold a turn pad, a blast pad or an apron
beside it is as good a texture as the runway, and the box slides onto it over a few frames (seen
at EGFD 17 at ~40 m: the box slid right onto the turn pad, the left sideline left the crop and was
not measured until the next re-detection). :func:`anchored_polygon` checks the tracked polygon
against the two sidelines the Kalman filter predicts and, when the polygon covers too little of
the runway between them, gives the runway quadrilateral they bound, which the pipeline re-seats
the tracker on (:meth:`RoiTracker.reanchor`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from vision.geometry import polygon_bbox
from vision.types import Line, Roi

__all__ = ["RoiTracker", "TrackerConfig", "anchored_polygon", "csrt_params"]


@dataclass(frozen=True)
class TrackerConfig:
    """redetect_every: re-detect (feature matching) every K frames even when tracking is fine
    (K = 1 disables tracking). scale: CSRT works on the frame resized by this. csrt: overrides of
    ``cv2.TrackerCSRT_Params`` fields by name (e.g. ``{"use_segmentation": False}``).
    min_box_px: a tracked box smaller than this (full-frame px, either side) is a failure.
    max_scale_change: a per-frame box size ratio beyond this is a failure (CSRT jumped)."""

    redetect_every: int = 10
    scale: float = 0.5
    # Measured on one core at 1280x720, scale 0.5 (bench/bench_vision.py): OpenCV's defaults cost
    # ~14 ms per update; without segmentation and colour names, 9 scales and a 64 px template
    # ~4 ms, and the runway (a high-contrast, textured box) is followed as well. On the slower
    # machine of bench/track_profile.py that was ~9 ms an update (CPU clock); 2 ADMM iterations
    # instead of 4, 5 scales instead of 9 and no channel reliability weights bring it to ~6 ms: the
    # filter is re-learnt every frame at a low rate and re-seated at each re-detection, so a less
    # converged solve costs no tracking (box centre within ~1 px of the 4-iteration one on average);
    # 5 scales of 2 % still span 8 % a frame, more than the runway grows between two frames.
    # padding 1.5 (OpenCV's 3): the 64 px template holds the box padded by this, so at 3 the runway
    # box was a third of it, ~5 HOG cells across; in 1.2 km fog at EGFD 05 the box then slid off the
    # faint runway onto the brighter graded strip below the threshold within 3-6 frames of a good
    # re-detection (~320 m out). At 1.5 it spans ~10 cells, at the same cost (the template, not the
    # padding, sets the feature maps' size), and still searches a quarter of the box's size either
    # way, several times the runway's motion between frames in light turbulence. Measured in
    # paper-tables-robust (F1 Canny / SF, with ``confirmed_track_through``): fog-crosswind 0.377 /
    # 0.467 -> 0.360 / 0.491, clear 0.850 / 0.864 -> 0.874 / 0.889, adverse 0.621 / 0.859 -> 0.639 /
    # 0.875, realistic camera 0.717 / 0.692 -> 0.775 / 0.721 (docs/vision-real-world.md).
    # psr_threshold 0.1 (OpenCV's 0.035): with the smaller padding CSRT's response on a frame from
    # which the runway has vanished stays above 0.035, and it no longer reports the loss (a uniform
    # grey frame, synthetic runway 300-1,000 m out: at padding 3 it failed at once, at 1.5 not in 5
    # frames); at 0.1 it fails at once again, while tracking a noisy synthetic approach 150-1,000 m
    # out never fails. Replays of recorded closed-loop frames (EGFD 05 clear, 1.2 km fog straight
    # in and with a 10 kt crosswind; 2,300 frames) give the same detections at 0.035 and 0.1.
    csrt: Mapping[str, object] = field(default_factory=lambda: {
        "use_segmentation": False, "use_color_names": False, "number_of_scales": 5, "template_size": 64.0,
        "padding": 1.5, "psr_threshold": 0.1, "admm_iterations": 2, "use_channel_weights": False})
    min_box_px: int = 6
    max_scale_change: float = 1.6
    # A box of at most 400 px² at ``scale`` (CSRT's 1-px cells, an unscaled template) is tracked at
    # the scale that gives it this area, up to 1. Measured on one core, 640x480, 9 scales, 64 px
    # template: a 20x42 px box costs 22-55 ms per update at scale 0.5 and 4-5 ms at scale 1 (3-px
    # cells). Larger boxes keep ``scale``: raising them to coarser cells follows them less closely.
    min_box_area_px: float = 1000.0
    # CSRT's init asserts on the windows of a very elongated box: at padding 1.5, of random boxes in
    # a 640x360 frame 0 of ~240 failed at aspect ratio 8, 2 at 9, 10 at 10, 47 at 11 (at padding 3
    # from ~38); seen in paper-tables and paper-pitch on boxes near the threshold. A box more
    # elongated than this is tracked as a box widened across its long axis (the polygon follows it).
    max_aspect: float = 8.0

    def __post_init__(self) -> None:
        if int(self.redetect_every) != self.redetect_every or self.redetect_every < 1:
            raise ValueError(f"redetect_every must be an integer >= 1, got {self.redetect_every}")
        if not 0 < self.scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {self.scale}")
        if not self.min_box_area_px >= 0:
            raise ValueError(f"min_box_area_px must be >= 0, got {self.min_box_area_px}")
        if not self.max_aspect >= 1:
            raise ValueError(f"max_aspect must be >= 1, got {self.max_aspect}")
        csrt_params(self.csrt)  # fail at configuration time on a misspelled field


def csrt_params(overrides: Mapping[str, object]) -> cv2.TrackerCSRT_Params:
    """``cv2.TrackerCSRT_Params`` with the named fields set; unknown names are errors."""
    p = cv2.TrackerCSRT_Params()
    known = sorted(a for a in dir(p) if not a.startswith("_"))
    for k, v in overrides.items():
        if k not in known:
            raise ValueError(f"unknown CSRT parameter {k!r}; known: {known}")
        setattr(p, k, v)
    return p


class RoiTracker:
    """Follows the runway RoI with CSRT; says when a re-detection is due."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._tracker: cv2.Tracker | None = None
        self._roi: Roi | None = None
        self._box0: np.ndarray | None = None  # (x, y, w, h) float at re-detection, full frame
        self._last_box: np.ndarray | None = None
        self.scale = self.config.scale  # of the current track: raised for a small box (see the module docstring)
        self.frames_since_detection = 0
        self.failed = True

    @property
    def active(self) -> bool:
        return self._tracker is not None and not self.failed

    @property
    def needs_redetection(self) -> bool:
        return (not self.active) or self.frames_since_detection >= self.config.redetect_every

    def _small(self, frame: np.ndarray) -> np.ndarray:
        s = self.scale
        if s == 1.0:
            return frame
        h, w = frame.shape[:2]
        return cv2.resize(frame, (max(8, round(w * s)), max(8, round(h * s))), interpolation=cv2.INTER_AREA)

    def init(self, frame: np.ndarray, roi: Roi) -> None:
        """Start tracking ``roi`` (found in ``frame`` by re-detection); when CSRT cannot take the box
        the tracker stays inactive (``needs_redetection``)."""
        x, y, w, h = roi.bbox
        area = max(float(w) * float(h), 1.0)
        s = self.config.scale
        if area * s * s <= 400.0:  # CSRT would use 1-px cells on an unscaled template
            s = min(1.0, max(s, math.sqrt(self.config.min_box_area_px / area)))
        self.scale = s
        small = self._small(frame)
        box = _csrt_box((x * s, y * s, w * s, h * s), small.shape[1], small.shape[0], self.config.max_aspect)
        self._tracker = cv2.TrackerCSRT.create(csrt_params(self.config.csrt))
        try:
            self._tracker.init(small, box)
        except cv2.error:
            # CSRT cuts its windows with asserted bounds that a very elongated box breaks (a box
            # _csrt_box could not widen, against the frame's edge): no track, the next frame re-detects
            self.reset()
            return
        self._roi = roi
        # the polygon is carried by the motion of the box CSRT follows (the RoI's own, unless widened)
        widened = max(w, h) > self.config.max_aspect * min(w, h)
        self._box0 = np.array(np.array(box) / s if widened else roi.bbox, dtype=np.float64)
        self._last_box = self._box0.copy()
        self.frames_since_detection = 0
        self.failed = False

    def reanchor(self, frame: np.ndarray, roi: Roi) -> None:
        """Re-seat the tracker on ``roi`` (the runway as the sidelines bound it, see
        :func:`anchored_polygon`) without counting it as a re-detection: the next one stays due
        when it was."""
        since = self.frames_since_detection
        self.init(frame, roi)
        self.frames_since_detection = since

    def postpone_redetection(self) -> None:
        """A due re-detection failed but the tracker still follows the runway: try again in
        ``redetect_every`` frames (the polygon stays mapped from the last re-detection)."""
        self.frames_since_detection = 0

    def reset(self) -> None:
        self._tracker = None
        self._roi = None
        self.failed = True

    def update(self, frame: np.ndarray) -> Roi | None:
        """Track into ``frame``; the moved RoI, or None (and ``failed``) when CSRT loses it."""
        if self._tracker is None or self._roi is None or self._box0 is None or self._last_box is None:
            raise RuntimeError("RoiTracker.update before init")
        self.frames_since_detection += 1
        try:
            ok, box = self._tracker.update(self._small(frame))
        except cv2.error:  # the same bounds as in init, for a box that grew elongated: a lost track
            ok, box = False, None
        if not ok:
            self.failed = True
            return None
        b = np.array(box, dtype=np.float64) / self.scale
        cfg = self.config
        ratio = b[2:] / np.maximum(self._last_box[2:], 1e-9)
        if min(b[2], b[3]) < cfg.min_box_px or np.any(ratio > cfg.max_scale_change) or \
                np.any(ratio < 1 / cfg.max_scale_change):
            self.failed = True
            return None
        self._last_box = b
        # affine map box0 -> b applied to the polygon found at re-detection
        k = b[2:] / self._box0[2:]
        poly = (self._roi.polygon - self._box0[:2]) * k + b[:2]
        h, w = frame.shape[:2]
        bbox = polygon_bbox(poly, w, h)
        if bbox is None:
            self.failed = True
            return None
        return Roi(poly, bbox, self._roi.reference, self._roi.inliers, None)


def _csrt_box(box: tuple[float, float, float, float], width: int, height: int,
              max_aspect: float) -> tuple[int, int, int, int]:
    """``box`` (x, y, w, h; float px of a ``width`` x ``height`` frame) as CSRT's integer box, its
    short side grown about its centre (within the frame) until the aspect ratio is at most
    ``max_aspect``."""
    x, y, w, h = box
    if w > max_aspect * h:
        grow = min(w / max_aspect, float(height)) - h
        y, h = y - grow / 2, h + grow
        y = min(max(y, 0.0), height - h)
    elif h > max_aspect * w:
        grow = min(h / max_aspect, float(width)) - w
        x, w = x - grow / 2, w + grow
        x = min(max(x, 0.0), width - w)
    return int(round(x)), int(round(y)), max(2, int(round(w))), max(2, int(round(h)))


def anchored_polygon(polygon: np.ndarray, left: Line, right: Line, min_overlap: float) -> np.ndarray | None:
    """The runway quadrilateral between the predicted ``left`` and ``right`` sidelines over the rows
    of the tracked ``polygon`` (near-left, near-right, far-right, far-left), when the polygon covers
    less than ``min_overlap`` of the runway's width there; None when the polygon is fine, or when
    the prediction does not bound a runway over those rows (nearly horizontal lines, sides crossed).

    The coverage is the share of the runway's horizontal span over the polygon's rows (from the
    left line's leftmost to the right line's rightmost crossing) that the polygon's span covers."""
    p = np.asarray(polygon, dtype=np.float64)
    y_near, y_far = float(max(p[0, 1], p[1, 1])), float(min(p[2, 1], p[3, 1]))
    if not y_near - y_far > 2.0:
        return None
    if min(abs(math.cos(left.theta)), abs(math.cos(right.theta))) < 0.05:
        return None  # within 3 deg of horizontal: no runway side
    xl_n, xl_f = left.u_at(y_near), left.u_at(y_far)
    xr_n, xr_f = right.u_at(y_near), right.u_at(y_far)
    if not (xr_n - xl_n > 2.0 and xr_f - xl_f > -2.0):
        return None  # the sides cross inside the rows: not a runway
    lo, hi = min(xl_n, xl_f), max(xr_n, xr_f)
    covered = max(0.0, min(hi, float(p[:, 0].max())) - max(lo, float(p[:, 0].min())))
    if covered >= min_overlap * (hi - lo):
        return None
    return np.array([[xl_n, y_near], [xr_n, y_near], [xr_f, y_far], [xl_f, y_far]])
