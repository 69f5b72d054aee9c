"""The onboard vision pipeline: frame (+ telemetry) in, :class:`vision.types.Detection` out.

Per frame::

    validate frame ──bad──▶ count it, coast on the Kalman prediction (LOST after coast_frames)
         │
    Kalman predict
         │
    re-detection due? ──yes──▶ features + matching against the bank + homography (vision.roi)
         │ no                      │ not found ─▶ coast
    CSRT update (vision.tracker) ──failed──▶ re-detection
         │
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
from dataclasses import dataclass, field

import cv2
import numpy as np

from vision.edges import Crop, EdgeConfig, EdgeDetector, crop_roi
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
from vision.kalman import KalmanConfig, SidelineKalman
from vision.lines import LinesConfig, find_sidelines, hough_lines, is_box, side_of
from vision.references import ReferenceBank
from vision.roi import RoiConfig, RoiDetector
from vision.selection import Expectation, horizon_line
from vision.tracker import RoiTracker, TrackerConfig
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
    lost_redetect_every: once re-detection has failed ``coast_frames`` times in a row with nothing
        tracked (the runway out of view, or beyond what the reference bank covers: below ~25 m on
        the default approach, after the decision), it runs on every this many frames only, the
        others reporting "not found" at once; 1 (the default) re-detects on every frame. Each failed
        re-detection costs a full feature detection and matching (~40 ms at 1280x720 on one core).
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
    lost_redetect_every: int = 1

    def __post_init__(self) -> None:
        if self.scale_source not in ("auto", "height", "width"):
            raise ValueError(f"scale_source must be 'auto', 'height' or 'width', got {self.scale_source!r}")
        if self.coast_frames < 1:
            raise ValueError(f"coast_frames must be >= 1, got {self.coast_frames}")
        if self.runway_width_m is not None and not self.runway_width_m > 0:
            raise ValueError(f"runway_width_m must be > 0, got {self.runway_width_m}")
        if self.trust_frames < 0:
            raise ValueError(f"trust_frames must be >= 0, got {self.trust_frames}")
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
        self.detector = RoiDetector(references, self.config.roi) if references is not None else None
        self.tracker = RoiTracker(self.config.tracker)
        self.edges = EdgeDetector(self.config.edges)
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
            roi, status, note = self._locate(img, timings)
        if roi is None:
            return self._coast(index, pred, note, timings, t_start)
        self._roi = roi

        t = time.perf_counter()
        region, mask = self._crop_region(roi, pred)
        crop = crop_roi(img, region, self.config.edges)
        edge_map = None
        if crop is not None:
            edge_map = self.edges.detect(crop.image, (mask - np.array(crop.origin)) * crop.scale)
        timings["edges"] = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        meas = None
        if crop is not None and edge_map is not None:
            prior = pred
            paper = self.config.lines.angle_rule == "paper"
            if paper and supplied and is_box(roi.polygon) and (pred[0] is None or pred[1] is None):
                prior = self._seed_priors(edge_map, crop, roi, pred)
            meas = find_sidelines(edge_map, crop, roi, self.config.lines, prior[0], prior[1],
                                  None if paper else self._expectation(telemetry))
        timings["lines"] = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        acc = self.kalman.update(meas.left if meas else None, meas.right if meas else None)
        timings["kalman"] = (time.perf_counter() - t) * 1e3
        n_meas = int(acc[0]) + int(acc[1])
        if n_meas == 0:
            self._misses += 1
            if self._misses >= self.config.coast_frames:
                return self._lost(index, "no sidelines measured for too long", timings, t_start)
            status = Status.COASTING
            note = note or "RoI found but no sideline measured"
        else:
            self._misses = 0
        return self._finish(index, status, roi, pred, meas, note, timings, t_start, telemetry)

    def _crop_region(self, roi: Roi, pred: tuple[Line | None, Line | None]) -> tuple[Roi, np.ndarray]:
        """The RoI to crop (its box grown to the mask's) and the ``(N, 2)`` convex mask polygon
        (frame px): the RoI polygon and, with ``mask_from_prior``, each predicted sideline between
        the polygon's near and far edges (where those crossings lie near the RoI)."""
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
        box = polygon_bbox(hull, self.intrinsics.width, self.intrinsics.height)
        if box is None:
            return roi, p
        x0, y0 = min(x, box[0]), min(y, box[1])
        x1, y1 = max(x + w, box[0] + box[2]), max(y + h, box[1] + box[3])
        return Roi(p, (x0, y0, x1 - x0, y1 - y0), roi.reference, roi.inliers, roi.homography), hull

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

    def _locate(self, img: np.ndarray, timings: dict[str, float]) -> tuple[Roi | None, Status, str]:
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
        res = self.detector.detect(img)
        timings["detect"] = (time.perf_counter() - t) * 1e3
        if res.roi is not None:
            self._not_found = self._backoff = 0
        elif not self.tracker.active:
            self._not_found += 1
        if res.roi is None:
            if self.tracker.active and self._redetect_failures < self.config.track_through_failures:
                self._redetect_failures += 1
                self.tracker.postpone_redetection()
                t = time.perf_counter()
                roi = self.tracker.update(img)
                timings["track"] = (time.perf_counter() - t) * 1e3
                if roi is not None:
                    return roi, Status.TRACKING, f"re-detection failed, tracking on: {res.reason}"
            self.tracker.reset()
            return None, Status.COASTING, f"runway not found: {res.reason}"
        self._redetect_failures = 0
        t = time.perf_counter()
        self.tracker.init(img, res.roi)
        timings["track_init"] = (time.perf_counter() - t) * 1e3
        # inlier count -> quality in [0.5, 1]: a bare minimum match is still a match
        self._roi_quality = 0.5 + 0.5 * min(1.0, res.roi.inliers / (4.0 * self.config.roi.min_inliers))
        return res.roi, Status.DETECTING, ""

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
                telemetry: Telemetry | None) -> Detection:
        t = time.perf_counter()
        left, right = self.kalman.left, self.kalman.right
        box = roi.bbox if roi is not None else (0, 0, self.intrinsics.width, self.intrinsics.height)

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
            c = image_centreline(left, right, v_ref, est, self.intrinsics)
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
            est = estimate_runway_one_side(line, side, self.intrinsics, up, h, cfg.runway_width_m, forward_cam=fwd)
        else:
            est = estimate_runway(left, right, self.intrinsics, up, height_m=h, runway_width_m=cfg.runway_width_m,
                                  forward_cam=fwd)
        if est is None or not (math.isfinite(est.lateral_offset_m) and math.isfinite(est.heading_error_deg)):
            return None
        return est
