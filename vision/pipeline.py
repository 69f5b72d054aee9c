"""The onboard vision pipeline: frame (+ telemetry) in, :class:`vision.types.Detection` out.

Per frame::

    validate frame ──bad──▶ count it, coast on the Kalman prediction (LOST after coast_frames)
         │
    Kalman predict
         │
    re-detection due? ──yes──▶ features + matching against the bank + homography (vision.roi)
         │ no                      │ not found ─▶ track on (track_through_failures; not counted
         │                         │              while both sidelines are measured), else coast
    CSRT update (vision.tracker) ──failed──▶ re-detection
         │  drifted off the predicted runway ─▶ re-seated on it (anchor_min_overlap)
    RoI crop ─▶ edges (vision.edges) ─▶ Hough, left/right, merge (vision.lines) ─▶ Kalman update
         │
    geometry: centreline, lateral offset and heading error (vision.geometry), confidence

The crop and the edge mask cover the RoI polygon *and* the Kalman prediction of each sideline
between the polygon's near and far edges. CSRT carries the polygon found at re-detection along
with a box, and the box drifts by a few pixels between re-detections: with the mask taken from
the polygon alone, a sideline that the drift puts outside it is cut from the edge map (close in,
where the RoI is upscaled, a few frame pixels are more than the mask's margin), and that side is
never measured while tracking.

A side is trusted while it was measured within the last ``trust_frames`` frames: only trusted
sides go into the offset and heading (both: the two-line estimate; one: that line, the height and
the known runway width; none: no estimate) and into the confidence, which is the RoI's quality
times the mean of the sides' weights (1 measured this frame, ``coast_decay`` per frame since).

Nothing here knows where frames come from: the same object runs on the rig, on a video file
(vision.io) or on a companion computer.

The paper's evaluation protocol judges edges, Hough and Kalman alone: ``process(frame, roi=...)``
takes the RoI from the caller (a labelled polygon, or a box from the user) instead of the feature
and tracking stages, and the pipeline then needs no reference bank (``references=None``). A box
(axis-aligned polygon) says nothing of where the sidelines run, so until the Kalman filter has a
prior the strongest near-vertical Hough line on each side of the box seeds the gate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from vision.edges import Crop, EdgeConfig, EdgeDetector, crop_roi, line_to_crop
from vision.geometry import (
    RunwayEstimate,
    body_forward_in_camera,
    camera_up_vector,
    clip_line_to_box,
    estimate_runway,
    estimate_runway_one_side,
    image_centreline,
    intersect,
    line_from_points,
    line_to_frame,
    polygon_bbox,
)
from vision.hough import warm_up as hough_warm_up
from vision.kalman import KalmanConfig, SidelineKalman
from vision.lens import distort_points, undistort_points
from vision.lines import LinesConfig, find_sidelines, hough_lines, is_box, side_of
from vision.references import ReferenceBank
from vision.roi import Keyframe, RoiConfig, RoiDetector
from vision.selection import Expectation, horizon_line
from vision.tracker import RoiTracker, TrackerConfig, anchored_polygon
from vision.types import Detection, FrameError, Intrinsics, Line, Roi, Sideline, Status, Telemetry

__all__ = ["PipelineConfig", "VisionPipeline", "roi_from_polygon", "validate_frame"]


@dataclass(frozen=True)
class PipelineConfig:
    """Everything the pipeline can be told; the hall maps the scenario into this.

    coast_frames: frames without any sideline measurement (bad frames included) before LOST.
    mount_pitch_deg: camera tilt below the aircraft's x axis.
    runway_width_m: known width (from the runway database); scales the offset when no height.
    scale_source: ``"auto"`` (height if telemetry has it, else width), ``"height"`` or ``"width"``.
    strict_frames: raise :class:`FrameError` on a bad frame instead of counting it and coasting.
    coast_decay: a side's confidence weight is multiplied by this per frame without a measurement.
    trust_frames: a side unmeasured for more frames than this is left out of the offset/heading
        estimate and the confidence (the Kalman filter forgets it after ``kalman.drop_after``).
    mask_from_prior: the crop and edge mask also cover the Kalman-predicted sidelines (see above).
    track_through_failures: a due re-detection that fails while CSRT still follows the runway is
        retried ``tracker.redetect_every`` frames later, this many times in a row, tracking on
        meanwhile (the reference bank may not cover the view, e.g. close in and off the centreline);
        0 drops the RoI at the first failure.
    confirmed_track_through: a failed re-detection after an interval in which both sidelines were
        measured on every tracked frame is not counted against ``track_through_failures``: the
        sidelines, gated by the filter's prediction and the pair geometry, confirm that CSRT still
        follows the runway. Close in the bank stops matching at all (in 1.2 km fog at EGFD 05 every
        re-detection inside ~300 m found 4-12 inliers against the nearest, 400 m reference) while
        the runway fills the crop; without this the RoI was dropped 30 frames later and never found
        again. False counts every failure.
    lost_redetect_every: once re-detection has failed ``coast_frames`` times in a row with nothing
        tracked (the runway out of view, or beyond what the reference bank covers: below ~25 m on
        the default approach, after the decision), it runs on every this many frames only, the
        others reporting "not found" at once; 1 (the default) re-detects on every frame. Each failed
        re-detection costs a full feature detection and matching (~40 ms at 1280x720 on one core).
    undistort_edges: with a distorted lens (``Intrinsics.distorted``), the RoI's edge pixels are
        undistorted before the lines are fitted and the lines reported in the undistorted image
        (:meth:`VisionPipeline._undistorted_edges`); False fits straight lines to the distorted image
        (a chord of each curved sideline), the lines then in the camera's pixels. No effect on a
        pinhole lens.
    max_roi_elevation_deg: with telemetry, a re-detected RoI with a corner more than this above the
        horizon (its viewing ray's elevation, from the attitude and the camera mount) is refused as
        "not found": the runway lies on the ground, and its far end, the corner nearest the horizon,
        is still ~0.8 deg below it 2 km out at 30 m. Such polygons come from homographies fitted to a
        few inliers against a reference taken much farther out (measured in 1.2 km fog at 230-250 m,
        18 inliers against the 473 m reference: far corners 2.9 and 18 deg above the horizon, where
        the true far end lies 0.9 deg below it), and the tracker would be re-seated on them. The 1 deg
        margin covers attitude error and a runway sloping up by 1 %. None: no check.
    anchor_min_overlap: while tracking with both sides trusted, a tracked polygon covering less
        than this share of the runway's width between the predicted sidelines (over its rows) has
        drifted off the runway (a turn pad or an apron beside the threshold carries CSRT's box
        along): the tracker is re-seated on the quadrilateral the prediction bounds
        (:func:`vision.tracker.anchored_polygon`). 0 never re-seats it.
    """

    roi: RoiConfig = field(default_factory=RoiConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    edges: EdgeConfig = field(default_factory=EdgeConfig)
    lines: LinesConfig = field(default_factory=LinesConfig)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    coast_frames: int = 15
    mount_pitch_deg: float = 0.0
    runway_width_m: float | None = None
    scale_source: str = "auto"
    strict_frames: bool = False
    coast_decay: float = 0.8
    trust_frames: int = 3
    mask_from_prior: bool = True
    track_through_failures: int = 3
    confirmed_track_through: bool = True
    lost_redetect_every: int = 1
    undistort_edges: bool = True
    anchor_min_overlap: float = 0.6
    max_roi_elevation_deg: float | None = 1.0

    def __post_init__(self) -> None:
        if self.scale_source not in ("auto", "height", "width"):
            raise ValueError(f"scale_source must be 'auto', 'height' or 'width', got {self.scale_source!r}")
        if self.coast_frames < 1:
            raise ValueError(f"coast_frames must be >= 1, got {self.coast_frames}")
        if self.runway_width_m is not None and not self.runway_width_m > 0:
            raise ValueError(f"runway_width_m must be > 0, got {self.runway_width_m}")
        if self.trust_frames < 0:
            raise ValueError(f"trust_frames must be >= 0, got {self.trust_frames}")
        if not 0.0 <= self.anchor_min_overlap <= 1.0:
            raise ValueError(f"anchor_min_overlap must be in [0, 1], got {self.anchor_min_overlap}")
        if self.max_roi_elevation_deg is not None and not math.isfinite(self.max_roi_elevation_deg):
            raise ValueError(f"max_roi_elevation_deg must be None or finite, got {self.max_roi_elevation_deg}")
        if self.lost_redetect_every < 1:
            raise ValueError(f"lost_redetect_every must be >= 1, got {self.lost_redetect_every}")


def validate_frame(frame: object, intrinsics: Intrinsics) -> np.ndarray:
    """Check a frame is a ``(H, W, 3)`` BGR or ``(H, W)`` grey uint8 array of the intrinsics' size.

    Returns it as ``(H, W, 3)`` uint8 BGR. Raises :class:`FrameError` saying what it got.
    """
    if frame is None:
        raise FrameError("frame is None (not decoded or corrupt)")
    if not isinstance(frame, np.ndarray):
        raise FrameError(f"frame must be a numpy array, got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise FrameError(f"frame must be uint8, got dtype {frame.dtype} (shape {frame.shape})")
    want = (intrinsics.height, intrinsics.width)
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if frame.ndim not in (2, 3) or (frame.ndim == 3 and frame.shape[2] != 3):
        raise FrameError(f"frame must be (H, W, 3) BGR or (H, W) grey, got shape {frame.shape}")
    if frame.shape[:2] != want:
        raise FrameError(f"frame is {frame.shape[1]}x{frame.shape[0]} but the intrinsics are for "
                         f"{want[1]}x{want[0]}")
    if frame.ndim == 2:
        frame = np.repeat(frame[:, :, None], 3, axis=2)
    return np.ascontiguousarray(frame)


def roi_from_polygon(polygon: np.ndarray, width: int, height: int) -> Roi:
    """A caller-supplied RoI: ``(4, 2)`` polygon near-left, near-right, far-right, far-left (px), or
    a box ``(x, y, w, h)`` given as its corners. Raises ValueError if it misses the frame."""
    p = np.asarray(polygon, dtype=np.float64)
    if p.shape != (4, 2) or not np.all(np.isfinite(p)):
        raise ValueError(f"RoI polygon must be (4, 2) finite corners, got shape {p.shape}")
    bbox = polygon_bbox(p, width, height)
    if bbox is None:
        raise ValueError(f"RoI {p.round(1).tolist()} lies outside the {width}x{height} frame")
    return Roi(p, bbox)


class VisionPipeline:
    """Runway detection, tracking and sideline estimation on a stream of frames.

    Args:
        config: pipeline configuration.
        references: the reference bank of the runway being approached; None when every frame's RoI
            is supplied by the caller (``process(frame, roi=...)``).
        intrinsics: the camera's intrinsics; frames must be of its size.
    """

    def __init__(self, config: PipelineConfig | None, references: ReferenceBank | None,
                 intrinsics: Intrinsics) -> None:
        self.config = config or PipelineConfig()
        self.intrinsics = intrinsics
        # a distorted lens: lines are fitted (and reported) in the undistorted image, whose
        # intrinsics are the same K with no distortion; a pinhole lens takes none of these paths
        self._undistort = intrinsics.distorted and self.config.undistort_edges
        self._line_intr = intrinsics.rectified() if self._undistort else intrinsics
        self._line_box = (_box_of(*_outline_bounds(np.array([[0.0, 0.0], [intrinsics.width - 1.0, 0.0],
                                                             [intrinsics.width - 1.0, intrinsics.height - 1.0],
                                                             [0.0, intrinsics.height - 1.0]]), intrinsics))
                          if self._undistort else (0, 0, intrinsics.width, intrinsics.height))
        self.detector = RoiDetector(references, self.config.roi) if references is not None else None
        self.tracker = RoiTracker(self.config.tracker)
        self.edges = EdgeDetector(self.config.edges)
        hough_warm_up()  # the lines stage's numba kernels, before the first frame
        self.kalman = SidelineKalman(self.config.kalman)
        self._not_found = 0  # re-detections failed in a row with nothing tracked (survives reset)
        self._backoff = 0  # frames since then (lost_redetect_every)
        # the back-off in force; starts at the configured one, the onboard module may raise it
        # once it has decided (see vision.onboard.OnboardComputer)
        self.lost_redetect_every = self.config.lost_redetect_every
        # failed re-detections in a row (nothing tracked) before the back-off applies; the onboard
        # module lowers it to 1 once it has decided
        self.lost_backoff_after = self.config.coast_frames
        self.reset()

    def reset(self) -> None:
        """Forget the runway (the next frame re-detects); keeps the frame counters."""
        self.tracker.reset()
        self.kalman.reset()
        self._roi: Roi | None = None
        self._roi_quality = 0.0
        self._misses = 0
        self._redetect_failures = 0
        self._lines_held = False  # both sidelines measured on every frame since the last failed re-detection
        self._keyframe: Keyframe | None = None  # the last accepted re-detection's frame (RoiConfig.keyframe)
        self._anchor_quality = 0.0  # the RoI quality of the last bank match (a keyframe chain's ceiling)
        if not hasattr(self, "frame_index"):
            self.frame_index = 0
            self.bad_frames = 0

    # ------------------------------------------------------------------ per frame

    def process(self, frame: np.ndarray | None, telemetry: Telemetry | None = None,
                roi: Roi | None = None) -> Detection:
        """One frame in, one detection out. Never raises on a bad frame unless ``strict_frames``.

        ``roi``: the runway RoI supplied by the caller (see :func:`roi_from_polygon`); the feature
        and tracking stages are skipped for this frame."""
        t_start = time.perf_counter()
        timings: dict[str, float] = {}
        index = self.frame_index
        self.frame_index += 1
        try:
            img = validate_frame(frame, self.intrinsics)
        except FrameError as exc:
            if self.config.strict_frames:
                raise
            self.bad_frames += 1
            pred = self.kalman.predict()
            return self._coast(index, pred, f"bad frame: {exc}", timings, t_start)
        pred = self.kalman.predict()

        supplied = roi is not None
        if roi is not None:
            self.tracker.reset()
            self._roi_quality = 1.0
            status, note = Status.DETECTING, "RoI supplied"
        else:
            roi, status, note = self._locate(img, timings, telemetry)
            if status is Status.TRACKING and roi is not None:
                roi = self._anchored(img, roi, pred)
        if roi is None:
            return self._coast(index, pred, note, timings, t_start)
        self._roi = roi

        t = time.perf_counter()
        line_roi = roi  # the RoI in the pixels the lines are fitted in
        points = None  # sub-pixel edge points for the refinement, where whole pixels lose them
        if self._undistort:
            crop, edge_map, line_roi, points = self._undistorted_edges(img, roi, pred)
        else:
            region, mask = self._crop_region(roi, pred)
            crop = crop_roi(img, region, self.config.edges)
            edge_map = None
            if crop is not None:
                edge_map = self.edges.detect(crop.image, (mask - np.array(crop.origin)) * crop.scale,
                                             self._bands(crop, pred), crop.noise_sigma, crop.scale)
        timings["edges"] = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        meas = None
        if crop is not None and edge_map is not None:
            paper = self.config.lines.angle_rule == "paper"
            # a side unmeasured for longer than trust_frames is drawn from the filter but gates
            # nothing: a stale prediction would reject the true sideline forever
            prior = pred if paper else tuple(p if ok else None for p, ok in zip(pred, self._trusted(), strict=True))
            if paper and supplied and is_box(line_roi.polygon) and (pred[0] is None or pred[1] is None):
                prior = self._seed_priors(edge_map, crop, line_roi, pred)
            meas = find_sidelines(edge_map, crop, line_roi, self.config.lines, prior[0], prior[1],
                                  None if paper else self._expectation(telemetry),
                                  points)
        timings["lines"] = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        # a tracked box with both sides trusted: the gate narrows to the runway's predicted width
        # (KalmanConfig.gate_width_frac), so a box CSRT slid off the runway onto cannot hand its lines
        # to the filter; a supplied or re-detected RoI is not the tracker's and keeps the fixed gate
        tracked = status is Status.TRACKING and all(self._trusted())
        gate = self.kalman.width_gate(float(line_roi.bbox[1] + line_roi.bbox[3])) if tracked else None
        acc = self.kalman.update(meas.left if meas else None, meas.right if meas else None, gate)
        timings["kalman"] = (time.perf_counter() - t) * 1e3
        n_meas = int(acc[0]) + int(acc[1])
        if n_meas < 2:
            self._lines_held = False
        if n_meas == 0:
            self._misses += 1
            if self._misses >= self.config.coast_frames:
                return self._lost(index, "no sidelines measured for too long", timings, t_start)
            status = Status.COASTING
            note = note or "RoI found but no sideline measured"
        else:
            self._misses = 0
        return self._finish(index, status, roi, pred, meas, note, timings, t_start, telemetry,
                            line_roi.bbox if self._undistort else None)

    def _anchored(self, img: np.ndarray, roi: Roi, pred: tuple[Line | None, Line | None]) -> Roi:
        """The tracked RoI, or the runway between the predicted sidelines when the tracker has
        drifted off it (``anchor_min_overlap``); the tracker is then re-seated on that."""
        left, right = pred
        if self.config.anchor_min_overlap <= 0 or left is None or right is None or not all(self._trusted()):
            return roi
        poly = undistort_points(roi.polygon, self.intrinsics) if self._undistort else roi.polygon
        quad = anchored_polygon(poly, left, right, self.config.anchor_min_overlap)
        if quad is None:
            return roi
        if self._undistort:
            quad = distort_points(quad, self.intrinsics)
        bbox = polygon_bbox(quad, self.intrinsics.width, self.intrinsics.height)
        if bbox is None:
            return roi
        moved = Roi(quad, bbox, roi.reference, roi.inliers, None)
        self.tracker.reanchor(img, moved)
        return moved

    def _undistorted_edges(self, img: np.ndarray, roi: Roi, pred: tuple[Line | None, Line | None]
                           ) -> tuple[Crop | None, np.ndarray | None, Roi, tuple[np.ndarray, np.ndarray] | None]:
        """Edges of a distorted lens's frame as an edge map of the *undistorted* image (module
        :mod:`vision.lens`): the RoI is undistorted, the mask (RoI and predicted sidelines) built
        there and distorted back to cut and mask the camera's own crop, whose edge pixels only are
        undistorted and drawn into an edge map on the undistorted RoI. Returns the crop of the
        undistorted image (for the photometric terms of the pair selection: resampled through a coarse
        map), its edge map, the undistorted RoI, and the edge points' ``(v, u)`` in that crop
        before rounding: Hough votes on the map's whole pixels, the refinement fits these (rounding
        an undistorted point again to the map's grid doubles the quantisation: measured on 45
        rendered frames through a 120 deg fisheye, 200-1,600 m, the RoI given, the median sideline
        error 1.42 -> 1.31 px (Canny) and 0.54 -> 0.48 px (SF) at 500-1,000 and 1,000-2,000 m)."""
        intr = self.intrinsics
        W, H = intr.width, intr.height
        poly_u = undistort_points(roi.polygon, intr)
        if is_box(roi.polygon):  # a box says nothing of the sides: keep it a box, around the curved one
            lo, hi = _outline_bounds(roi.polygon, intr)
            poly_u = np.array([[lo[0], hi[1]], [hi[0], hi[1]], [hi[0], lo[1]], [lo[0], lo[1]]])
        lo, hi = poly_u.min(axis=0), poly_u.max(axis=0)
        roi_u = Roi(poly_u, _box_of(lo, hi), roi.reference, roi.inliers, roi.homography)
        _, hull_u = self._crop_region(roi_u, pred, clip=False)
        # the mask's outline, distorted back: dense enough to follow the curve its edges become
        mask_raw = distort_points(_densify(hull_u, 12), intr)
        mask_raw = cv2.convexHull(mask_raw.astype(np.float32)).reshape(-1, 2).astype(np.float64)
        box = polygon_bbox(np.vstack([mask_raw, roi.polygon]), W, H)
        if box is None:
            return None, None, roi_u, None
        crop = crop_roi(img, Roi(roi.polygon, box), self.config.edges)
        if crop is None:
            return None, None, roi_u, None
        edges = self.edges.detect(crop.image, (mask_raw - np.array(crop.origin)) * crop.scale,
                                  noise=crop.noise_sigma, scale=crop.scale)
        # the undistorted crop: the undistorted hull's box with the same margin, no larger than ~the raw crop
        hlo, hhi = hull_u.min(axis=0), hull_u.max(axis=0)
        m = self.config.edges.margin_frac * (hhi - hlo) + self.config.edges.mask_margin_px / crop.scale
        ulo, uhi = hlo - m, hhi + m
        s = min(crop.scale, 1.25 * max(crop.image.shape[:2]) / float(max(uhi - ulo)))
        w_u, h_u = int(math.ceil((uhi[0] - ulo[0]) * s)) + 1, int(math.ceil((uhi[1] - ulo[1]) * s)) + 1
        origin = (float(ulo[0]), float(ulo[1]))
        vs, us = np.nonzero(edges)
        raw = np.stack([us / crop.scale + crop.origin[0], vs / crop.scale + crop.origin[1]], axis=1)
        fu = (undistort_points(raw, intr) - ulo) * s
        cu = np.rint(fu).astype(np.intp)
        ok = (cu[:, 0] >= 0) & (cu[:, 0] < w_u) & (cu[:, 1] >= 0) & (cu[:, 1] < h_u)
        edge_u = np.zeros((h_u, w_u), np.uint8)
        edge_u[cu[ok, 1], cu[ok, 0]] = 255
        image_u = _resample(crop, intr, origin, s, (w_u, h_u))
        return Crop(image_u, origin, s, (poly_u - ulo) * s), edge_u, roi_u, (fu[ok, 1], fu[ok, 0])

    def _crop_region(self, roi: Roi, pred: tuple[Line | None, Line | None],
                     clip: bool = True) -> tuple[Roi, np.ndarray]:
        """The RoI to crop (its box grown to the mask's) and the ``(N, 2)`` convex mask polygon
        (frame px): the RoI polygon and, with ``mask_from_prior``, each predicted sideline between
        the polygon's near and far edges (where those crossings lie near the RoI). ``clip`` False:
        the undistorted image, which extends beyond the frame (only the hull is of use then)."""
        p = roi.polygon
        if not self.config.mask_from_prior or (pred[0] is None and pred[1] is None):
            return roi, p
        try:
            near_edge, far_edge = line_from_points(p[0], p[1]), line_from_points(p[3], p[2])
        except ValueError:
            return roi, p
        x, y, w, h = roi.bbox
        lo = np.array([x - 0.5 * w, y - 0.5 * h])
        hi = np.array([x + 1.5 * w, y + 1.5 * h])
        pts = [p]
        for line in pred:
            if line is None:
                continue
            ends = [intersect(line, near_edge), intersect(line, far_edge)]
            if any(e is None or not np.all((e >= lo) & (e <= hi)) for e in ends):
                continue  # nearly parallel to an edge, or far from the RoI: no use as a mask
            pts.append(np.array(ends))
        if len(pts) == 1:
            return roi, p
        hull = cv2.convexHull(np.vstack(pts).astype(np.float32)).reshape(-1, 2).astype(np.float64)
        if not clip:
            return roi, hull
        box = polygon_bbox(hull, self.intrinsics.width, self.intrinsics.height)
        if box is None:
            return roi, p
        x0, y0 = min(x, box[0]), min(y, box[1])
        x1, y1 = max(x + w, box[0] + box[2]), max(y + h, box[1] + box[3])
        return Roi(p, (x0, y0, x1 - x0, y1 - y0), roi.reference, roi.inliers, roi.homography), hull

    def _bands(self, crop: Crop, pred: tuple[Line | None, Line | None]) -> list[Line] | None:
        """The predicted sidelines in crop px, around which the Structured Forests run alone
        (``EdgeConfig.sf_band_px``), when both are predicted and trusted; None (the whole crop)
        otherwise: a side that has not been measured lately may be anywhere. (A distorted lens's
        edges, :meth:`_undistorted_edges`, take the whole crop: its lines are curves there.)"""
        c = self.config.edges
        if c.method != "sf" or c.sf_band_px <= 0 or pred[0] is None or pred[1] is None \
                or not all(self._trusted()):
            return None
        return [line_to_crop(ln, crop) for ln in pred]

    def _expectation(self, tel: Telemetry | None) -> Expectation:
        """What telemetry and the runway data tell the pair selection: the horizon (attitude and
        the camera mount) and, with the height, the metric width test."""
        cfg = self.config
        if tel is None:
            return Expectation(runway_width_m=cfg.runway_width_m)
        up = camera_up_vector(tel.roll_deg, tel.pitch_deg, cfg.mount_pitch_deg)
        return Expectation(horizon=horizon_line(self.intrinsics.K, up), K=self.intrinsics.K, up_cam=up,
                           height_m=tel.height_above_runway_m, runway_width_m=cfg.runway_width_m)

    def _trusted(self) -> tuple[bool, bool]:
        """Which sides were measured within the last ``trust_frames`` frames."""
        k = self.kalman
        return (k.initialised[0] and k.misses[0] <= self.config.trust_frames,
                k.initialised[1] and k.misses[1] <= self.config.trust_frames)

    def _side_confidence(self) -> float:
        """Mean over the two sides of 1 (measured this frame), ``coast_decay`` per frame since, 0
        once untrusted or never measured."""
        w = 0.0
        for side, ok in enumerate(self._trusted()):
            if ok:
                w += self.config.coast_decay ** self.kalman.misses[side]
        return w / 2

    def _seed_priors(self, edges: np.ndarray, crop: Crop, roi: Roi,
                     pred: tuple[Line | None, Line | None]) -> tuple[Line | None, Line | None]:
        """The strongest near-vertical Hough line on each side of a box RoI, where no prediction."""
        cfg = self.config.lines
        near, far = roi.centre_line
        v_ref = float((near[1] + far[1]) / 2)
        thr = max(cfg.min_votes, int(cfg.votes_frac * float(np.ptp(crop.polygon[:, 1]))))
        best: dict[int, Line | None] = {-1: pred[0], 1: pred[1]}
        for rho, theta, _votes in hough_lines(edges, thr, cfg):  # strongest first
            line = line_to_frame(Line.canonical(rho, theta), crop.origin, crop.scale)
            if abs(line.theta) > math.radians(cfg.max_from_vertical_deg):
                continue
            s = side_of(line, near, far, v_ref)
            if best[s] is None:
                best[s] = line
        return best[-1], best[1]

    def _above_horizon(self, roi: Roi, tel: Telemetry | None) -> str | None:
        """Why ``roi`` cannot be the runway (a corner too far above the horizon), or None."""
        limit = self.config.max_roi_elevation_deg
        if limit is None or tel is None or not tel.attitude_known:
            return None
        up = camera_up_vector(tel.roll_deg, tel.pitch_deg, self.config.mount_pitch_deg)
        corners = undistort_points(roi.polygon, self.intrinsics) if self.intrinsics.distorted else roi.polygon
        rays = np.hstack([corners, np.ones((len(corners), 1))]) @ np.linalg.inv(self.intrinsics.K).T
        sin_el = rays @ (up / np.linalg.norm(up)) / np.linalg.norm(rays, axis=1)
        top = math.degrees(math.asin(float(np.clip(sin_el.max(), -1.0, 1.0))))
        if top <= limit:
            return None
        return f"RoI corner {top:.1f} deg above the horizon (> {limit:g} deg): not the runway"

    def _locate(self, img: np.ndarray, timings: dict[str, float],
                telemetry: Telemetry | None = None) -> tuple[Roi | None, Status, str]:
        """Track the RoI, or re-detect it when due or when tracking fails."""
        if self.detector is None:
            return None, Status.COASTING, "no RoI supplied and no reference bank to find one"
        if not self.tracker.needs_redetection:
            t = time.perf_counter()
            roi = self.tracker.update(img)
            timings["track"] = (time.perf_counter() - t) * 1e3
            if roi is not None:
                return roi, Status.TRACKING, ""
        every = self.lost_redetect_every
        if every > 1 and not self.tracker.active and self._not_found >= self.lost_backoff_after:
            self._backoff += 1
            if self._backoff % every:
                return None, Status.COASTING, (f"runway not found by {self._not_found} re-detections in a row: "
                                               f"re-detecting every {every} frames")
        t = time.perf_counter()
        # a keyframe only when one is held (RoiConfig.keyframe): a detector of the caller's own keeps detect(frame)
        res = self.detector.detect(img) if self._keyframe is None else self.detector.detect(img, self._keyframe)
        timings["detect"] = (time.perf_counter() - t) * 1e3
        if res.roi is not None and (why := self._above_horizon(res.roi, telemetry)):
            res = replace(res, roi=None, reason=why)
        if res.roi is not None:
            self._not_found = self._backoff = 0
        elif not self.tracker.active:
            self._not_found += 1
        if res.roi is None:
            confirmed = self.config.confirmed_track_through and self._lines_held
            if self.tracker.active and (confirmed or self._redetect_failures < self.config.track_through_failures):
                if not confirmed:
                    self._redetect_failures += 1
                self._lines_held = True  # until a tracked frame misses a side
                self.tracker.postpone_redetection()
                t = time.perf_counter()
                roi = self.tracker.update(img)
                timings["track"] = (time.perf_counter() - t) * 1e3
                if roi is not None:
                    return roi, Status.TRACKING, f"re-detection failed, tracking on: {res.reason}"
            self.tracker.reset()
            return None, Status.COASTING, f"runway not found: {res.reason}"
        self._redetect_failures = 0
        self._lines_held = True
        t = time.perf_counter()
        self.tracker.init(img, res.roi)
        timings["track_init"] = (time.perf_counter() - t) * 1e3
        # inlier count -> quality in [0.5, 1]: a bare minimum match is still a match
        quality = 0.5 + 0.5 * min(1.0, res.roi.inliers / (4.0 * self.config.roi.min_inliers))
        if res.roi.keyframe > 0:
            # a keyframe match (the same light, ten frames on) finds many inliers; it vouches for the
            # runway no more than the bank match its chain began from
            self._roi_quality = min(quality, self._anchor_quality)
        else:
            self._roi_quality = self._anchor_quality = quality
        if self.config.roi.keyframe:
            self._keyframe = self.detector.keyframe(res.roi) or self._keyframe
        note = res.reason if res.roi.keyframe > 0 else ""
        return res.roi, Status.DETECTING, note

    def _coast(self, index: int, pred: tuple[Line | None, Line | None], note: str,
               timings: dict[str, float], t_start: float) -> Detection:
        self._misses += 1
        if self._misses >= self.config.coast_frames or (pred[0] is None and pred[1] is None):
            return self._lost(index, note, timings, t_start)
        return self._finish(index, Status.COASTING, self._roi, pred, None, note, timings, t_start, None)

    def _lost(self, index: int, note: str, timings: dict[str, float], t_start: float) -> Detection:
        self.reset()
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        return Detection(index, Status.LOST, 0.0, bad_frames=self.bad_frames, note=note, timings_ms=timings)

    def _finish(self, index: int, status: Status, roi: Roi | None, pred: tuple[Line | None, Line | None],
                meas: object, note: str, timings: dict[str, float], t_start: float,
                telemetry: Telemetry | None, line_box: tuple[int, int, int, int] | None = None) -> Detection:
        """``line_box``: the RoI box in the lines' pixels (the undistorted RoI's, for a distorted lens)."""
        t = time.perf_counter()
        left, right = self.kalman.left, self.kalman.right
        box = roi.bbox if roi is not None else (0, 0, self.intrinsics.width, self.intrinsics.height)
        if self._undistort:
            box = line_box or (self._line_box if roi is None else _box_of(*_outline_bounds(roi.polygon,
                                                                                          self.intrinsics)))

        def side(line: Line | None) -> Sideline | None:
            return None if line is None else Sideline(line, clip_line_to_box(line, box))

        trusted = self._trusted()
        est = self._estimate(left if trusted[0] else None, right if trusted[1] else None, telemetry)
        stale = [n for n, ok, ln in (("left", trusted[0], left), ("right", trusted[1], right))
                 if ln is not None and not ok]
        if stale:
            why = f"{' and '.join(stale)} sideline unmeasured for over {self.config.trust_frames} frames: not used"
            note = f"{note}; {why}" if note else why
        confidence = self._roi_quality * self._side_confidence()
        centre = None
        if left is not None and right is not None:
            v_ref = box[1] + box[3] / 2
            c = image_centreline(left, right, v_ref, est, self._line_intr)
            centre = side(c)
        timings["geometry"] = (time.perf_counter() - t) * 1e3
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        return Detection(
            frame_index=index,
            status=status,
            confidence=float(min(1.0, max(0.0, confidence))),
            roi=roi,
            left=side(left),
            right=side(right),
            centreline=centre,
            measured_left=getattr(meas, "left", None),
            measured_right=getattr(meas, "right", None),
            predicted_left=pred[0],
            predicted_right=pred[1],
            hough=getattr(meas, "lines", ()),
            lateral_offset_m=None if est is None else est.lateral_offset_m,
            heading_error_deg=None if est is None else est.heading_error_deg,
            runway_width_m=None if est is None else est.runway_width_m,
            vanishing_point=None if est is None else est.vanishing_point,
            bad_frames=self.bad_frames,
            note=note,
            undistorted=self._undistort,
            timings_ms=timings,
        )

    def _estimate(self, left: Line | None, right: Line | None, tel: Telemetry | None) -> RunwayEstimate | None:
        """Offset and heading from the trusted sides: both lines, or one line with the height and the
        known width (None without them)."""
        if (left is None and right is None) or tel is None:
            return None
        cfg = self.config
        up = camera_up_vector(tel.roll_deg, tel.pitch_deg, cfg.mount_pitch_deg)
        h = tel.height_above_runway_m
        if cfg.scale_source == "width" or (cfg.scale_source == "auto" and h is None):
            h = None
        elif cfg.scale_source == "height" and h is None:
            return None
        fwd = body_forward_in_camera(cfg.mount_pitch_deg)
        if left is None or right is None:
            if h is None or cfg.runway_width_m is None:
                return None
            side, line = (1, right) if left is None else (-1, left)
            est = estimate_runway_one_side(line, side, self._line_intr, up, h, cfg.runway_width_m, forward_cam=fwd)
        else:
            est = estimate_runway(left, right, self._line_intr, up, height_m=h, runway_width_m=cfg.runway_width_m,
                                  forward_cam=fwd)
        if est is None or not (math.isfinite(est.lateral_offset_m) and math.isfinite(est.heading_error_deg)):
            return None
        return est


def _box_of(lo: np.ndarray, hi: np.ndarray) -> tuple[int, int, int, int]:
    """The integer ``(x, y, w, h)`` box around ``[lo, hi]`` (unclipped: undistorted pixels may lie off
    the frame)."""
    x0, y0 = int(math.floor(lo[0])), int(math.floor(lo[1]))
    return x0, y0, max(1, int(math.ceil(hi[0])) - x0 + 1), max(1, int(math.ceil(hi[1])) - y0 + 1)


def _densify(poly: np.ndarray, per_edge: int) -> np.ndarray:
    """``(N * per_edge, 2)`` points along the closed polygon's edges (its corners included)."""
    p = np.asarray(poly, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    t = np.arange(per_edge)[None, :, None] / per_edge
    return (p[:, None, :] + t * (q - p)[:, None, :]).reshape(-1, 2)


def _outline_bounds(poly: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` bounds of the undistorted image of a polygon drawn in the camera's pixels (its
    edges are curves there)."""
    pts = undistort_points(_densify(poly, 16), intr)
    return pts.min(axis=0), pts.max(axis=0)


def _interp_matrix(n: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Node positions ``0, step, 2 step, ...`` covering ``[0, n - 1]`` and the ``(n, nodes)`` matrix
    interpolating node values linearly to every position ``0 .. n - 1``."""
    k = max(1, math.ceil((n - 1) / step))
    nodes = np.arange(k + 1, dtype=np.float64) * step
    x = np.arange(n, dtype=np.float64) / step
    i = np.minimum(np.floor(x).astype(np.intp), k - 1)
    f = x - i
    A = np.zeros((n, k + 1))
    A[np.arange(n), i] = 1 - f
    A[np.arange(n), i + 1] = f
    return nodes, A



def _resample(crop: Crop, intr: Intrinsics, origin: tuple[float, float], s: float,
              size: tuple[int, int]) -> np.ndarray:
    """The undistorted image on the crop grid ``(c / s + origin)``, resampled from the camera's crop.
    The lens map is smooth, so it is computed on a grid every 8 px and interpolated bilinearly."""
    w, h = size
    gx, ax = _interp_matrix(w, 8)
    gy, ay = _interp_matrix(h, 8)
    uu, vv = np.meshgrid(gx, gy)
    und = np.stack([uu / s + origin[0], vv / s + origin[1]], axis=-1)
    raw = (distort_points(und, intr) - np.array(crop.origin)) * crop.scale
    mx = (ay @ raw[..., 0] @ ax.T).astype(np.float32)
    my = (ay @ raw[..., 1] @ ax.T).astype(np.float32)
    return cv2.remap(crop.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
