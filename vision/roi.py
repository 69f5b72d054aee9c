"""Runway region of interest by feature matching against the reference bank.

The frame is detected once (at the bank's working scale), matched against every reference with
Lowe's ratio test, and a homography is fitted for the references with the most matches; the one
with the most inliers wins and its runway polygon is carried into the frame. The runway and its
surroundings are (nearly) one plane, so a homography is the right model for the whole view.

Cost (1280x720, one core, 12 references): OpenCV's classic RANSAC takes ~25 ms per fit here and
runs to ``maxIters`` whenever there is no acceptable model (every frame while the runway is lost),
so the default is OpenCV's USAC (LO-RANSAC with local optimisation, ~0.2 ms per fit, its own fixed
seed: the same input gives the same homography). For any method the iterations are capped at what
finding an acceptable model needs (``confidence`` of drawing one all-inlier sample when the inlier
fraction is the least that would be accepted, or would beat the best fit so far), and references
with fewer matches than the best fit's inliers are not fitted (they cannot win).

The bank's view mask (vision.references) keeps features off the airframe in the frame as in the
references.

A result is rejected as "not found" when it is degenerate: too few inliers, a polygon that is
not convex, flipped (a mirror homography), of implausible area or outside the frame.

With ``RoiConfig.lights`` a frame where matching finds nothing is searched for the runway's light
pattern (vision.lights_roi: two converging rows of edge lights, dark frames only); such a RoI has
no reference (-1) and no homography, and its ``inliers`` are the lights on the two rows.

Keyframes (``RoiConfig.keyframe``): the bank's references are drawn by the rig (or cut from another
flight), under a few conditions and at a few ranges; close in, in fog, they stop matching (in 1.2 km
fog at EGFD 05, from ~330 m on the best reference keeps 4-12 inliers) while the runway's markings
are in plain view. The frame of an accepted re-detection is itself a reference for the next ones:
its features within the runway polygon (grown by ``keyframe_margin_frac`` of its size about its
centre: the ground plane around the runway, no sky) and the polygon are kept
(:meth:`RoiDetector.keyframe`), and a re-detection that the bank cannot make is tried against it,
taken ten frames later in the same light and the same fog. The bank comes first: a keyframe is
matched only when no bank reference gives an acceptable RoI, so each bank match re-anchors the
chain, and a chain of keyframe matches ends after ``keyframe_max_links`` links, once the threshold
is out of view (a near corner off the frame or on the view mask: the carried outline then reaches
off the frame), and when the caller forgets the runway. A keyframe RoI names the bank reference its
chain began from and counts its links (``Roi.keyframe``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import cv2
import numpy as np

from vision.geometry import polygon_area, polygon_bbox, polygon_intersection_area
from vision.references import ReferenceBank, detect_features, fit_mask
from vision.types import Roi

__all__ = ["Keyframe", "RoiConfig", "RoiDetector", "RoiResult"]

_METHODS = {"usac": cv2.USAC_DEFAULT, "ransac": cv2.RANSAC, "magsac": cv2.USAC_MAGSAC, "lmeds": cv2.LMEDS}


@dataclass(frozen=True)
class RoiConfig:
    """Matching and acceptance thresholds.

    ratio: Lowe's ratio test (0.75 as in the paper). method: ``"usac"`` (cv2.USAC_DEFAULT, fastest
    here and at least as accurate as RANSAC on our approaches), ``"ransac"`` (cv2.RANSAC),
    ``"magsac"`` (cv2.USAC_MAGSAC) or ``"lmeds"``. reproj_threshold_px: inlier distance in
    full-frame pixels. max_candidates: homographies are fitted only for this many references with
    the most ratio-test matches (the rest cannot win). min_inliers / min_inlier_ratio: below these
    the match is chance. min_area_frac / max_area_frac: polygon area as a fraction of the frame.
    min_visible_frac: fraction of the polygon's area that must lie inside the frame.
    ransac_iters: the most iterations of one fit (fewer when fewer suffice, see the module
    docstring); confidence: of finding an acceptable model when there is one. lights: when no
    reference matches, look for the runway's edge-light rows (night; see the module docstring).
    keyframe: when no reference matches, match the keyframe (the last accepted re-detection's
    frame, see the module docstring); keyframe_margin_frac: its features are kept within its
    polygon grown by this fraction of its size; keyframe_max_links: keyframe matches in a row
    (without a bank match between) after which the chain ends.
    """

    ratio: float = 0.75
    method: str = "usac"
    reproj_threshold_px: float = 4.0
    max_candidates: int = 4
    min_inliers: int = 15
    min_inlier_ratio: float = 0.25
    min_area_frac: float = 2e-4
    max_area_frac: float = 0.9
    min_visible_frac: float = 0.3
    ransac_iters: int = 2000
    confidence: float = 0.995
    lights: bool = False
    keyframe: bool = False
    keyframe_margin_frac: float = 0.25
    keyframe_max_links: int = 30

    def __post_init__(self) -> None:
        if not 0 < self.ratio < 1:
            raise ValueError(f"ratio must be in (0, 1), got {self.ratio}")
        if self.method not in _METHODS:
            raise ValueError(f"method must be one of {sorted(_METHODS)}, got {self.method!r}")
        if self.min_inliers < 4:
            raise ValueError(f"min_inliers must be >= 4 (a homography has 8 dof), got {self.min_inliers}")
        if self.max_candidates < 1:
            raise ValueError(f"max_candidates must be >= 1, got {self.max_candidates}")
        if not 0 <= self.keyframe_margin_frac <= 2:
            raise ValueError(f"keyframe_margin_frac must be in [0, 2], got {self.keyframe_margin_frac}")
        if self.keyframe_max_links < 1:
            raise ValueError(f"keyframe_max_links must be >= 1, got {self.keyframe_max_links}")


@dataclass(frozen=True)
class Keyframe:
    """An earlier frame's features around its runway polygon, matched when the bank fails.

    ``points`` ``(N, 2)`` float32 frame px and ``descriptors`` ``(N, D)`` of the features within the
    grown polygon; ``polygon`` ``(4, 2)`` the runway there; ``reference`` the bank reference the
    chain began from; ``links`` keyframe matches since that bank match (0: the frame matched the bank)."""

    points: np.ndarray
    descriptors: np.ndarray
    polygon: np.ndarray
    reference: int
    links: int


@dataclass(frozen=True)
class RoiResult:
    """What re-detection found. ``roi`` is None when nothing acceptable was found and ``reason``
    says why. ``matches[i]`` ratio-test matches with reference i; ``inliers[i]`` homography inliers
    (-1 where no homography was fitted)."""

    roi: Roi | None
    reason: str
    matches: tuple[int, ...]
    inliers: tuple[int, ...]
    n_keypoints: int
    timings_ms: dict[str, float]


class RoiDetector:
    """Finds the runway polygon in a frame with a :class:`ReferenceBank`."""

    def __init__(self, bank: ReferenceBank, config: RoiConfig | None = None) -> None:
        if len(bank) == 0:
            raise ValueError("RoiDetector: the reference bank is empty; build it with 10-15 reference images")
        self.bank = bank
        self.config = config or RoiConfig()
        self._matcher = bank.detector.matcher()
        self._norm = bank.detector.norm
        hamming = self._norm in (cv2.NORM_HAMMING, cv2.NORM_HAMMING2)
        self._dist_type = cv2.CV_32S if hamming else cv2.CV_32F
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # the last frame's keypoints, descriptors

    def detect(self, frame: np.ndarray, keyframe: Keyframe | None = None) -> RoiResult:
        """Find the runway in ``frame`` (``(H, W)`` or ``(H, W, 3)`` uint8); with ``keyframe`` (and
        ``RoiConfig.keyframe``) matched against it when no bank reference gives an acceptable RoI."""
        cfg = self.config
        t0 = time.perf_counter()
        kp, desc = detect_features(self.bank.detector, frame, self.bank.work_scale, self.bank.contrast,
                                   self.bank.mask)  # the frame's airframe is the references'
        self._last = (kp, desc)
        t1 = time.perf_counter()
        n_refs = len(self.bank)
        matches: list[tuple[np.ndarray, np.ndarray]] = []
        counts = []
        for ref in self.bank.references:
            src, dst = self._match(desc, kp, ref.descriptors, ref.points)
            matches.append((src, dst))
            counts.append(len(src))
        t2 = time.perf_counter()
        order = np.argsort(counts)[::-1][: cfg.max_candidates]
        inliers = [-1] * n_refs
        best: tuple[int, np.ndarray] | None = None
        for i in order:
            src, dst = matches[i]
            if len(src) < cfg.min_inliers:
                inliers[i] = 0
                continue
            need = cfg.min_inliers if best is None else max(cfg.min_inliers, inliers[best[0]] + 1)
            if len(src) < need:
                break  # candidates come by match count: none of the rest can beat the best fit
            H, n_in = self._fit(src, dst, need)
            inliers[i] = n_in
            if H is not None and (best is None or n_in > inliers[best[0]]):
                best = (int(i), H)
        t3 = time.perf_counter()
        timings = {"features": (t1 - t0) * 1e3, "match": (t2 - t1) * 1e3, "homography": (t3 - t2) * 1e3}
        h, w = frame.shape[:2]
        if best is None:
            roi, why = None, self._why_no_fit(counts, inliers)
        else:
            i, H = best
            roi, why = self.check_homography(H, i, inliers[i], counts[i], w, h)
        if roi is None and cfg.keyframe and keyframe is not None and keyframe.links < cfg.keyframe_max_links:
            t4 = time.perf_counter()
            roi, why = self._from_keyframe(keyframe, desc, kp, w, h, why)
            timings["keyframe"] = (time.perf_counter() - t4) * 1e3
        if roi is None and cfg.lights:
            t4 = time.perf_counter()
            roi, why = self._from_lights(frame, why)
            timings["lights"] = (time.perf_counter() - t4) * 1e3
        return RoiResult(roi, why, tuple(counts), tuple(inliers), len(kp), timings)

    def keyframe(self, roi: Roi) -> Keyframe | None:
        """The last detected frame as a keyframe with runway ``roi`` (the RoI accepted from that
        frame's :meth:`detect`); None before any detection or when no feature lies near the runway."""
        if self._last is None:
            return None
        kp, desc = self._last
        poly = np.asarray(roi.polygon, np.float64)
        c = poly.mean(axis=0)
        grown = c + (poly - c) * (1.0 + 2.0 * self.config.keyframe_margin_frac)
        inside = _inside_convex(kp[:, :2].astype(np.float64), grown) if len(kp) else np.zeros(0, bool)
        if int(inside.sum()) < self.config.min_inliers:
            return None
        return Keyframe(kp[inside, :2].astype(np.float32).copy(), desc[inside].copy(), poly.copy(),
                        roi.reference, roi.keyframe)

    def _from_keyframe(self, kf: Keyframe, desc: np.ndarray, kp: np.ndarray, w: int, h: int,
                       why_not: str) -> tuple[Roi | None, str]:
        """The RoI from a homography keyframe -> frame, or ``(None, why)`` naming both failures."""
        cfg = self.config
        src, dst = self._match(desc, kp, kf.descriptors, kf.points)
        name = f"keyframe (link {kf.links + 1} from reference {kf.reference})"
        if len(src) < cfg.min_inliers:
            return None, f"{why_not}; {name}: {len(src)} ratio-test matches < min_inliers {cfg.min_inliers}"
        H, n_in = self._fit(src, dst, cfg.min_inliers)
        if H is None:
            return None, f"{why_not}; {name}: the homography fit failed ({len(src)} matches)"
        roi, why = self._checked(H, kf.polygon, name, kf.reference, n_in, len(src), w, h)
        if roi is None:
            return None, f"{why_not}; {why}"
        if not self._threshold_in_view(roi.polygon, w, h):
            return None, f"{why_not}; {name}: the threshold is out of view (below the frame or behind the airframe)"
        roi = Roi(roi.polygon, roi.bbox, kf.reference, n_in, H, keyframe=kf.links + 1)
        return roi, f"ok ({name}: {n_in} inliers; bank: {why_not})"

    def _threshold_in_view(self, polygon: np.ndarray, w: int, h: int) -> bool:
        """Both near corners (the threshold's ends) inside the frame and off the bank's view mask.
        Once the threshold has passed out of view a keyframe's carried outline extends off the frame
        (measured in paper-tables-robust: chains kept through the flare, beyond ~90 m, gave RoIs
        whose sidelines were wrong where the plain pipeline had coasted)."""
        near = polygon[:2]
        if not np.all((near[:, 0] >= 0) & (near[:, 0] <= w - 1) & (near[:, 1] >= 0) & (near[:, 1] <= h - 1)):
            return False
        if self.bank.mask is None:
            return True
        m = fit_mask(self.bank.mask, (h, w))
        return bool(all(m[int(round(v)), int(round(u))] for u, v in near))

    def _from_lights(self, frame: np.ndarray, why_not: str) -> tuple[Roi | None, str]:
        """The RoI from the runway's light pattern, or ``(None, why)`` naming both failures."""
        from vision.lights_roi import find_runway_lights

        found = find_runway_lights(frame)
        h, w = frame.shape[:2]
        if found.polygon is None or found.edges is None:
            return None, f"{why_not}; runway lights: {found.reason}"
        poly = found.polygon
        frac = polygon_area(poly) / (w * h)
        bbox = polygon_bbox(poly, w, h)
        if bbox is None or not self.config.min_area_frac <= frac <= self.config.max_area_frac:
            return None, f"{why_not}; runway lights: polygon covers {frac:.2e} of the frame"
        n = int(sum(len(r.lights) for r in found.edges))
        return Roi(poly, bbox, -1, n, None), f"ok (runway lights: {n} edge lights, feature match: {why_not})"

    def _why_no_fit(self, counts: list[int], inliers: list[int]) -> str:
        """Why no homography came out: too few matches everywhere, or every fit tried failed."""
        cfg = self.config
        best = max(counts, default=0)
        if best < cfg.min_inliers:
            return f"no reference had {cfg.min_inliers} ratio-test matches (best {best})"
        tried = [i for i, n in enumerate(inliers) if n >= 0 and counts[i] >= cfg.min_inliers]
        return (f"every homography fit failed ({len(tried)} reference{'s' if len(tried) != 1 else ''} with "
                f">= {cfg.min_inliers} ratio-test matches tried, best {best} matches)")

    def _fit(self, src: np.ndarray, dst: np.ndarray, need: int) -> tuple[np.ndarray | None, int]:
        """The homography ``src -> dst`` (None when the fit fails) and its inlier count, fitted with
        the iterations finding ``need`` inliers takes (:meth:`_iterations`)."""
        cfg = self.config
        H, mask = cv2.findHomography(src, dst, _METHODS[cfg.method], cfg.reproj_threshold_px,
                                     maxIters=self._iterations(len(src), need), confidence=cfg.confidence)
        return H, (int(mask.sum()) if H is not None and mask is not None else 0)

    def _iterations(self, n_matches: int, need: int) -> int:
        """Fit iterations for ``n_matches`` matches of which at least ``need`` (and the acceptance
        ratio) must be inliers: enough to draw one all-inlier sample of 4 with ``confidence`` at
        that inlier fraction, at most ``ransac_iters``."""
        cfg = self.config
        eps = max(need / n_matches, cfg.min_inlier_ratio)
        if eps >= 1.0:
            return 1
        p_good = eps ** 4
        k = math.log(1.0 - cfg.confidence) / math.log1p(-p_good) if p_good > 1e-12 else math.inf
        return int(max(1, min(cfg.ransac_iters, math.ceil(k))))

    def _match(self, desc: np.ndarray, kp: np.ndarray, ref_desc: np.ndarray,
               ref_pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ratio-test matches as ``(M, 1, 2)`` float32 reference points and frame points.

        The two nearest reference descriptors of each frame descriptor come from
        ``cv2.batchDistance`` (what ``BFMatcher.knnMatch`` runs, without building DMatch objects)."""
        empty = np.zeros((0, 1, 2), np.float32)
        if len(desc) < 2 or len(ref_desc) < 2:
            return empty, empty
        dist, nidx = cv2.batchDistance(desc, ref_desc, self._dist_type, normType=self._norm, K=2)
        d = dist.astype(np.float64)  # the ratio test in double, as on DMatch.distance
        keep = (nidx[:, 1] >= 0) & (d[:, 0] < self.config.ratio * d[:, 1])
        q = np.flatnonzero(keep)
        if not len(q):
            return empty, empty
        t = nidx[q, 0]
        return ref_pts[t].reshape(-1, 1, 2).astype(np.float32), kp[q, :2].reshape(-1, 1, 2).astype(np.float32)

    def check_homography(self, H: np.ndarray, index: int, n_in: int, n_matches: int, w: int,
                         h: int) -> tuple[Roi | None, str]:
        """The RoI for homography ``H`` (reference ``index`` -> a ``w`` x ``h`` frame) with ``n_in``
        inliers of ``n_matches``, or ``(None, why)`` when the result is degenerate."""
        ref = self.bank.references[index]
        return self._checked(H, ref.polygon, f"reference {index} ({ref.name})", index, n_in, n_matches, w, h)

    def _checked(self, H: np.ndarray, ref_polygon: np.ndarray, name: str, index: int, n_in: int,
                 n_matches: int, w: int, h: int) -> tuple[Roi | None, str]:
        cfg = self.config
        if n_in < cfg.min_inliers:
            return None, f"{name}: {n_in} inliers < min_inliers {cfg.min_inliers}"
        if n_in < cfg.min_inlier_ratio * n_matches:
            return None, f"{name}: inlier ratio {n_in}/{n_matches} < {cfg.min_inlier_ratio}"
        src = ref_polygon.reshape(-1, 1, 2)
        # points must stay in front: w' = h3 . (x, y, 1) keeps one sign over the polygon
        wp = (np.hstack([ref_polygon, np.ones((4, 1))]) @ H[2])
        if not (np.all(wp > 0) or np.all(wp < 0)):
            return None, f"{name}: homography sends the polygon through infinity"
        poly = cv2.perspectiveTransform(src, H).reshape(4, 2).astype(np.float64)
        if not np.all(np.isfinite(poly)):
            return None, f"{name}: non-finite polygon"
        if not cv2.isContourConvex(poly.astype(np.float32).reshape(-1, 1, 2)):
            return None, f"{name}: transformed polygon is not convex"
        if _signed_area(poly) * _signed_area(ref_polygon) <= 0:
            return None, f"{name}: homography mirrors the runway"
        frac = polygon_area(poly) / (w * h)
        if not cfg.min_area_frac <= frac <= cfg.max_area_frac:
            return None, (f"{name}: polygon covers {frac:.2e} of the frame, outside "
                          f"[{cfg.min_area_frac:g}, {cfg.max_area_frac:g}]")
        frame_poly = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], np.float64)
        vis = polygon_intersection_area(poly, frame_poly)
        if vis < cfg.min_visible_frac * polygon_area(poly):
            return None, f"{name}: only {vis / polygon_area(poly):.0%} of the polygon is inside the frame"
        bbox = polygon_bbox(poly, w, h)
        if bbox is None:
            return None, f"{name}: polygon box is empty inside the frame"
        return Roi(poly, bbox, index, n_in, H), "ok"


def _inside_convex(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: which ``(N, 2)`` points lie inside (or on) the convex ``polygon`` (either winding)."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    cross = ((b[:, 0] - a[:, 0])[None, :] * (points[:, 1:2] - a[None, :, 1])
             - (b[:, 1] - a[:, 1])[None, :] * (points[:, 0:1] - a[None, :, 0]))
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def _signed_area(p: np.ndarray) -> float:
    return 0.5 * float(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))
