"""Edge maps inside the runway RoI: Structured Forests (the paper's choice) or Canny (baseline).

Only the RoI is processed: the frame is cropped to the RoI box grown by a margin, resized so its
longer side is ``work_size_px`` (so the Hough vote thresholds and the cost are independent of
how far away the runway is), and the edge map is masked to the runway polygon grown by
``mask_margin_px``, which removes field boundaries and taxiways around the runway.

Structured Forests: OpenCV's ``StructuredEdgeDetection.detectEdges`` on a float32 RGB image in
[0, 1], then ``computeOrientation`` and ``edgesNms`` (r=2, s=0, m=1, OpenCV's defaults), then a
threshold. By default (``sf_backend="fast"``) all three run in :mod:`vision.sf.fast`, which gives
the same bits as OpenCV several times faster: the forest evaluates ``sf_trees`` trees per location
(2 by default: 6 ms for a 320x240 map on one core, held-out ODS 0.651 against 0.657 with the
file's 4 and 0.633 with 1) on buffers preallocated for the working size (the crop is at most
``work_size_px`` on its longer side), and in :meth:`EdgeDetector.detect` the orientation and NMS
are computed only at pixels whose edge value exceeds ``sf_threshold`` (the others cannot pass
the threshold, so the binary map is unchanged). With a polygon, only the pixels of its mask are
kept, so the fast backend runs the forest only at the locations whose votes reach the mask grown by
NMS's reach (the orientation's smoothing and Sobel, the interpolated neighbours: 5 px) and NMS only
on the mask: the same bits as the whole crop, masked (on the bench's crops ~10 % of the locations
are skipped, about what finding them costs; the bands below skip more). ``sf_stride`` evaluates
the forest every so many pixels (None: the file's 2). Stride 4 has a quarter of the locations but
loses quality: on eval-edges' default held-out set (216 crops) ODS 0.395 with 4 trees and 0.387
with 2, against 0.398 at stride 2 with 2 trees, and on the bench's approach the largest sideline
error doubles (bench/track_profile.py ``--stride``).
``sf_backend="opencv"`` runs ``cv2.ximgproc`` itself.

Bands (``sf_band_px`` > 0, off by default): the caller passes the predicted sidelines (crop px;
the pipeline does when both sides are predicted and trusted) and the SF edges are kept only within
``sf_band_px`` of one of them, so the forest skips the runway's middle and its surroundings; inside
the bands the forest's edges are the whole crop's, bit for bit (snapped, below, they may move up to
``sf_snap_px`` out of them). Off by default because it drops every edge
away from the prediction (markings, a second edge of a wide stripe, a sideline the filter has lost
track of by more than the band), which the Hough and pair stages would otherwise see; on the bench's
approach (bench/track_profile.py ``--band``) the decisions are identical at 8 px and the edge stage
~0.7 ms faster (CPU clock, one core).

The model file is checked by :func:`vision.sf.model.validate_model` first, because
OpenCV's loader trusts it blindly (a bad file can crash the process).

Canny: on the grey crop after a 5x5 Gaussian (sigma 1.0). Thresholds are either fixed
(``canny_low``/``canny_high``) or, by default, automatic from the crop's gradient magnitude:
high = the ``canny_high_percentile`` of |Sobel gradient|, low = ``canny_low_ratio`` * high. A
percentile of the gradient (rather than of intensity, as "median auto-Canny" does) keeps a
fixed fraction of the strongest gradients whatever the contrast of the day, with a floor
(``canny_min_high``) so a flat crop yields no edges rather than amplified noise.

Low contrast (``min_span``): fog scales the runway's contrast against its surroundings by the
transmission ``exp(-3.912 d / V)`` (Koschmieder), 14 % at 600 m in 1.2 km fog, and both detectors
are tuned on daylight contrast: the forest's strength stays under ``sf_threshold`` and Canny's
``canny_min_high`` floor takes over, so a runway in plain view gives no edges at all. A crop whose
grey levels inside the runway polygon (grown by ``mask_margin_px``) span fewer than ``min_span``
levels between their ``span_percentiles`` is first stretched linearly about its mid-level to that
span (at most ``max_gain`` times, so the noise of a flat crop is not made into texture). A crop with
daylight contrast spans more and is left exactly as it was.

Sensor noise (``sf_noise_gate``, ``sf_noise_target``): the shipped forest was trained on renders
with at most ~2.5 grey levels of noise and fires on a noisy sensor's grain as on texture (on a
realistic camera, 6 grey levels of noise under 6 km haze, most of its edges beyond 900 m lie inside
the runway). :func:`crop_roi` estimates the noise of the crop's source pixels (:func:`noise_sigma`:
Immerkaer's kernel, which cancels on planar grey levels, with the median of its response so that
edges and lights do not count), and a crop above ``sf_noise_gate`` is blurred before the forest by
the Gaussian that leaves ``sf_noise_target`` of it (:func:`adaptive_blur_sigma`). Frames rendered
without sensor noise estimate 0-1.3 grey levels, under the gate, and keep their edges bit for bit.
Measured with the RoI given (the paper-tables-roi realistic-camera runs replayed frame by frame
through the pipeline, EGFD 05 + EGHF 05): SF F1 0.671 without, 0.777 with the fixed 5x5
``sf_blur_sigma`` 1.6, 0.823 / 0.841 / 0.832 with a target of 1.2 / 0.8 / 0.6 grey levels; Canny
0.859. A fixed ``sf_blur_sigma`` > 0 replaces the adaptive blur.

Snapping to the gradient (``sf_snap_px``, 3 by default): the forest says well which edges are the
runway's (it is not fooled by texture, paint or a noisy sensor's grain as Canny's thresholds are),
less well where they are once its input is degraded: its output is an average of overlapping
predicted 16 x 16 patches, and on a hazy, stretched or noise-blurred crop its non-maximum-suppressed
edges wander by a pixel or two either side of the boundary, while Canny's sit on the gradient's
maximum. So, in a crop that was stretched for low contrast or blurred for sensor noise (above),
each forest edge pixel whose nearest Canny edge pixel lies within ``sf_snap_px`` px is replaced by
that pixel; forest edges with none (a boundary too faint for Canny's thresholds) are kept as they
are, and Canny edges that are no forest edge's nearest are dropped. Canny's edges for it are those
of ``method="canny"`` with the same configuration (its blur, thresholds and noise floor), on the
crop after the stretch and before the forest's noise blur.

A clean, contrasted crop is not snapped (``sf_snap_always`` snaps it too): there the forest's own
edges are sub-pixel (paper-pitch's clear EGFD 17 runs: median endpoint error 0.36 px) and Canny's
strongest edge is not always the runway's outline (a side stripe's inner edge); snapping every
crop raised those runs' median angle errors from 0.2-0.8 to 0.5-2 deg and cost the sweep F1 0.909
-> 0.865, and on ``bench vision``'s synthetic approach (grass as bright as the stripes: Canny marks
only the stripe's inner edge, 1.6 px inside) the median line error went from 0.5 to 1.2 px. Only
the nearest Canny pixel is taken for the same reason (every pixel of a disc takes in both edges of
a stripe). Measured in the loop with the RoI given, snapping every crop (paper-tables-roi's cases,
EGFD 05 + EGHF 05, F1 clear / fog-crosswind / realistic camera; a first form that kept every Canny
pixel within the radius): the forest alone 0.924 / 0.616 / 0.843, within 1 px 0.926 / 0.619 / 0.852,
2 px 0.929 / 0.637 / 0.874, 3 px 0.931 / 0.646 / 0.881, 4 px 0.928 / 0.644 / 0.886, 6 px 0.931 /
0.646 / 0.877; Canny 0.919 / 0.635 / 0.872. 0 keeps the forest's own edges (the paper's method).

``canny_stats="roi"`` takes those statistics over the runway polygon (grown by ``mask_margin_px``)
instead of the whole crop, when the polygon is given: the grass, sky and apron around the RoI then
do not set the thresholds of the runway's own edges. ``canny_noise_k`` > 0 adds a noise floor: high
is at least ``canny_noise_k`` times the median gradient magnitude of those pixels (most pixels are
not on an edge, so the median gradient measures the sensor noise after the blur), and low at
least ``canny_noise_k / 2`` times it, so a noisy or compressed frame does not turn its noise into edges.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vision import _mask_kernels as MK
from vision import _numba
from vision.sf.fast import FastEdgeDetector
from vision.sf.model import save_model, validate_model
from vision.types import Line, Roi

__all__ = ["DEFAULT_SF_MODEL", "Crop", "EdgeConfig", "EdgeDetector", "adaptive_blur_sigma", "band_mask", "crop_roi",
           "line_to_crop", "noise_sigma", "snap_edges", "untied_l2_threshold"]

# The shipped model, trained on rendered runway scenes (``runway-sitl train-edges``).
DEFAULT_SF_MODEL = Path(__file__).resolve().parent / "models" / "sf_runway.yml.gz"


@dataclass(frozen=True)
class EdgeConfig:
    method: str = "canny"  # "canny" or "sf"
    model_path: str | None = None  # Structured Forests model for method "sf"; None: DEFAULT_SF_MODEL
    work_size_px: int = 256  # longer side of the resized crop; 0 keeps the native size
    max_upscale: float = 2.0  # small (distant) RoIs are enlarged at most this much
    margin_frac: float = 0.12  # RoI box grown by this fraction of its size on each side
    mask_margin_px: int = 12  # edges kept within this distance (work px) of the runway polygon
    blur_sigma: float = 1.0
    canny_low: float | None = None  # fixed thresholds (both or neither)
    canny_high: float | None = None
    canny_high_percentile: float = 92.0
    canny_low_ratio: float = 0.4
    # The floor and the noise floor together (measured in the closed loop, paper-tables-robust's
    # clear / fog-crosswind / realistic-camera runs, Canny F1): floor 40 and no noise floor 0.874 /
    # 0.360 / 0.775; floor 20 0.874 / 0.553 / 0.746 (the far, hazy, noisy crops then give noise
    # edges); floor 20 with k 3 0.874 / 0.553 / 0.809. In 1.2 km fog the runway's edges beyond ~600 m
    # have Sobel magnitudes of 20-40 after the span stretch, under the old floor of 40.
    canny_min_high: float = 20.0
    canny_stats: str = "crop"  # "crop" or "roi": where the automatic thresholds' statistics come from
    canny_noise_k: float = 3.0  # >0: high >= k * median gradient (a noise floor), low >= k/2 * median
    sf_threshold: float = 0.1  # on the NMS'd Structured Forests edge strength
    sf_trees: int | None = 2  # trees evaluated per location; None: the model file's numberOfTreesToEvaluate
    sf_stride: int | None = None  # px between forest locations; None: the model file's (2)
    sf_backend: str = "fast"  # "fast" (vision.sf.fast: OpenCV's output, faster) or "opencv" (cv2.ximgproc)
    # > 0: with the fast backend, when the caller gives the predicted sidelines (bands), edges only
    # within this distance (work px) of them, the forest run only there (module docstring); 0: off
    sf_band_px: float = 0.0
    nms_radius: int = 2
    nms_boundary: int = 0
    nms_multiplier: float = 1.0
    # low-contrast stretch (module docstring): 0 turns it off
    min_span: float = 48.0
    span_percentiles: tuple[float, float] = (2.0, 98.0)
    max_gain: float = 6.0
    # Gaussian blur (sigma in crop px, 5x5) of the crop before the forest: 0 leaves it as it is. The
    # shipped forest was trained on clean renders and fires on sensor noise. Measured with the RoI
    # given (paper-tables-roi, SF, EGFD + EGHF): realistic-camera (noise 6, motion blur, haze)
    # F1 0.671 -> 0.750 (1.0) -> 0.777 (1.6); clear 0.925 -> 0.920 -> 0.914. Canny blurs by
    # blur_sigma always. > 0 replaces the noise-adaptive blur below.
    sf_blur_sigma: float = 0.0
    # Noise-adaptive blur before the forest (module docstring, "Sensor noise"), used when sf_blur_sigma
    # is 0: a crop whose source pixels carry more sensor noise than sf_noise_gate grey levels is
    # blurred until sf_noise_target remains. 0 turns it off.
    sf_noise_gate: float = 2.0
    sf_noise_target: float = 0.8
    # In crops stretched or noise-blurred, the forest's edges moved onto Canny's where one lies within
    # this many crop px (module docstring, "Snapping to the gradient"); 0: the forest's own edges
    sf_snap_px: int = 3
    sf_snap_always: bool = False  # snap clean crops too (by default only stretched or noise-blurred ones)

    def __post_init__(self) -> None:
        if not 0 <= self.sf_blur_sigma <= 5:
            raise ValueError(f"sf_blur_sigma must be in [0, 5], got {self.sf_blur_sigma}")
        if not 0 <= self.sf_noise_gate <= 50:
            raise ValueError(f"sf_noise_gate must be in [0, 50] grey levels, got {self.sf_noise_gate}")
        if not 0 < self.sf_noise_target <= 50:
            raise ValueError(f"sf_noise_target must be in (0, 50] grey levels, got {self.sf_noise_target}")
        if not (isinstance(self.sf_snap_px, int) and 0 <= self.sf_snap_px <= 8):
            raise ValueError(f"sf_snap_px must be an integer in [0, 8] crop px, got {self.sf_snap_px!r}")
        if not self.min_span >= 0 or not self.max_gain >= 1:
            raise ValueError(f"min_span must be >= 0 and max_gain >= 1, got {self.min_span}, {self.max_gain}")
        lo, hi = self.span_percentiles
        if not 0 <= lo < hi <= 100:
            raise ValueError(f"span_percentiles must be 0 <= low < high <= 100, got {self.span_percentiles}")
        if self.method not in ("canny", "sf"):
            raise ValueError(f"method must be 'canny' or 'sf', got {self.method!r}")
        if self.canny_stats not in ("crop", "roi"):
            raise ValueError(f"canny_stats must be 'crop' or 'roi', got {self.canny_stats!r}")
        if not self.canny_noise_k >= 0:
            raise ValueError(f"canny_noise_k must be >= 0, got {self.canny_noise_k}")
        if self.sf_backend not in ("fast", "opencv"):
            raise ValueError(f"sf_backend must be 'fast' or 'opencv', got {self.sf_backend!r}")
        if not self.sf_band_px >= 0:
            raise ValueError(f"sf_band_px must be >= 0, got {self.sf_band_px}")
        if self.sf_trees is not None and self.sf_trees < 1:
            raise ValueError(f"sf_trees must be None or >= 1, got {self.sf_trees}")
        if self.sf_stride is not None and (self.sf_stride < 2 or self.sf_stride % 2):
            raise ValueError(f"sf_stride must be None or an even number >= 2 (a multiple of the forest's "
                             f"shrink, 2), got {self.sf_stride}")
        if self.method == "sf" and not self.model_path:
            object.__setattr__(self, "model_path", str(DEFAULT_SF_MODEL))
        if (self.canny_low is None) != (self.canny_high is None):
            raise ValueError("give both canny_low and canny_high, or neither (automatic thresholds)")
        if self.work_size_px and self.work_size_px < 32:
            raise ValueError(f"work_size_px must be 0 or >= 32, got {self.work_size_px}")


@dataclass(frozen=True)
class Crop:
    """A RoI crop: ``image`` ``(h, w, 3)`` uint8; crop pixel = (frame pixel - origin) * scale
    (``origin`` is fractional: it absorbs the half-pixel shift of resizing); ``polygon`` the runway
    polygon in crop pixels."""

    image: np.ndarray
    origin: tuple[float, float]
    scale: float
    polygon: np.ndarray
    # the sensor noise of the source pixels (grey levels, :func:`noise_sigma`), when the edge
    # method uses it (the forest's adaptive blur); None otherwise
    noise_sigma: float | None = None


# Immerkaer's noise kernel: the difference of two Laplacians, zero on any locally planar image;
# its response to white noise of std s has std 6 s (the root of the sum of its squared weights).
_NOISE_KERNEL = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)


def untied_l2_threshold(t: float) -> float:
    """``t`` moved to where no pixel's L2 gradient can equal it: ``sqrt(floor(t**2) + 0.5)``.

    With ``L2gradient`` Canny compares each pixel's integer ``gx**2 + gy**2`` (3x3 Sobel of a uint8
    image) with the threshold's square, and OpenCV 5.1 breaks a tie one way on one code path and the
    other way on another: which path a pixel takes depends on OpenCV's thread count, so pixels
    exactly at a threshold came out edges in one process and not in another. Thresholds drawn from
    the gradient's own percentiles are often such ties (a percentile of integer-valued squares is
    often one pixel's magnitude itself, and so is 3 x the median).
    A half-integer square cannot tie. Where ``t**2`` is not an integer the edges are those of ``t``
    itself; where it is, a pixel exactly at the threshold is now always below it."""
    if t <= 0:
        return t
    return math.sqrt(math.floor(t * t) + 0.5)


def snap_edges(forest: np.ndarray, gradient: np.ndarray, radius_px: int) -> np.ndarray:
    """The forest's edge map with its edges moved onto the gradient's (module docstring, "Snapping to
    the gradient"): each pixel of ``forest`` (0 / 255) whose nearest pixel of ``gradient`` (Canny's
    0 / 255 map) lies within ``radius_px`` is replaced by that pixel, and the others are kept. Only
    the nearest: a painted side stripe gives Canny two edges a few pixels apart, and the forest's
    edge on the runway's outline must not pull in the stripe's inner one. ``forest`` itself for a
    radius of 0 or when ``gradient`` is empty."""
    if radius_px <= 0:
        return forest
    fv, fu = np.nonzero(forest)
    gv, gu = np.nonzero(gradient)
    if fv.size == 0 or gv.size == 0:
        return forest
    # labels number the gradient's pixels in raster order from 1, as np.nonzero lists them
    dist, label = cv2.distanceTransformWithLabels(cv2.bitwise_not(gradient), cv2.DIST_L2, 5,
                                                  labelType=cv2.DIST_LABEL_PIXEL)
    near = dist[fv, fu] <= radius_px
    nearest = label[fv[near], fu[near]] - 1
    out = np.zeros_like(forest)
    out[gv[nearest], gu[nearest]] = 255
    out[fv[~near], fu[~near]] = 255
    return out


def noise_sigma(image: np.ndarray, max_side: int = 128) -> float:
    """The standard deviation (grey levels) of white sensor noise in ``image`` (``(h, w, 3)`` BGR
    or ``(h, w)`` grey uint8), at its own pixels: Immerkaer's kernel, with the median absolute
    response (x 1.4826, a Gaussian's std per MAD) instead of the mean, so the edges, lights and
    markings that do respond to the kernel do not count as noise. Measured on the central
    ``max_side`` x ``max_side`` px at most (noise is the same everywhere; 16k samples fix the
    median to ~1 %). 0 for an image under 3x3; saturates at ~63 (responses clipped at 255)."""
    h, w = image.shape[:2]
    if min(h, w) < 3:
        return 0.0
    y0, x0 = max(0, (h - max_side) // 2), max(0, (w - max_side) // 2)
    image = image[y0: y0 + max_side, x0: x0 + max_side]
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    r = cv2.filter2D(grey, cv2.CV_16S, _NOISE_KERNEL, borderType=cv2.BORDER_REFLECT)[1:-1, 1:-1]
    # the median of |r| from its histogram (np.median's value, several times faster)
    hist = cv2.calcHist([cv2.convertScaleAbs(r)], [0], None, [256], [0, 256]).ravel()
    counts = np.cumsum(hist)
    n = int(counts[-1])
    lo = int(np.searchsorted(counts, (n - 1) // 2, side="right"))
    hi = int(np.searchsorted(counts, n // 2, side="right"))
    return float(1.4826 * (0.5 * (lo + hi)) / 6.0)


_MAX_ADAPTIVE_SIGMA = 8.0  # crop px: beyond, a 256-px crop's runway edges blur into their surroundings


def adaptive_blur_sigma(noise: float | None, scale: float, cfg: EdgeConfig) -> float:
    """The Gaussian sigma (crop px) that brings white noise of std ``noise`` (source px) down to
    ``cfg.sf_noise_target`` in a crop resized by ``scale``; 0 when the noise is under
    ``cfg.sf_noise_gate`` (or the gate is 0, or the noise unknown). A Gaussian of sigma ``b`` (px
    of white noise) leaves ``1 / (2 sqrt(pi) b)`` of its std; the crop's pixels are ``scale`` source
    px, whether the resize averaged the noise (scale < 1) or spread it (scale > 1)."""
    if noise is None or cfg.sf_noise_gate <= 0 or noise <= cfg.sf_noise_gate:
        return 0.0
    return float(min(_MAX_ADAPTIVE_SIGMA, scale * noise / (2.0 * math.sqrt(math.pi) * cfg.sf_noise_target)))


def crop_roi(frame: np.ndarray, roi: Roi, cfg: EdgeConfig) -> Crop | None:
    """Cut the RoI (grown by ``cfg.margin_frac``) out of ``frame`` and resize it; None if empty.
    With the forest's adaptive blur on, the crop carries the noise of its source pixels."""
    h, w = frame.shape[:2]
    x, y, bw, bh = roi.bbox
    gx, gy = round(bw * cfg.margin_frac), round(bh * cfg.margin_frac)
    x0, y0 = max(0, x - gx), max(0, y - gy)
    x1, y1 = min(w, x + bw + gx), min(h, y + bh + gy)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    img = frame[y0:y1, x0:x1]
    noise = noise_sigma(img) if cfg.method == "sf" and cfg.sf_noise_gate > 0 and cfg.sf_blur_sigma <= 0 else None
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    s = 1.0
    if cfg.work_size_px:
        s = min(cfg.work_size_px / max(img.shape[:2]), cfg.max_upscale)
        if abs(s - 1.0) > 1e-6:
            # fx = fy = s and no dsize: OpenCV then maps exactly c = (p + 0.5) s - 0.5
            img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
        else:
            s = 1.0
    # c = (p - x0 + 0.5) s - 0.5 = (p - origin) s with origin = x0 - 0.5 + 0.5 / s
    origin = (x0 - 0.5 + 0.5 / s, y0 - 0.5 + 0.5 / s)
    poly = (roi.polygon - np.array(origin)) * s
    return Crop(np.ascontiguousarray(img), origin, float(s), poly, noise)


def line_to_crop(line: Line, crop: Crop) -> Line:
    """``line`` (frame px) in the crop's pixels (crop = (frame - origin) * scale)."""
    n = line.normal
    return Line((line.r - crop.origin[0] * n[0] - crop.origin[1] * n[1]) * crop.scale, line.theta)


def band_mask(shape: tuple[int, int], lines: Sequence[Line], half_width: float) -> np.ndarray:
    """``(h, w)`` uint8, 255 on the pixels within ``half_width`` px of at least one of ``lines``
    (same pixels as the lines)."""
    h, w = shape
    u = np.arange(w, dtype=np.float64)
    v = np.arange(h, dtype=np.float64)
    out = np.zeros(shape, bool)
    for ln in lines:
        c, s = math.cos(ln.theta), math.sin(ln.theta)
        out |= np.abs((v * s - ln.r)[:, None] + (u * c)[None, :]) <= half_width
    return out.view(np.uint8) * np.uint8(255)


def _symmetric_half_widths(element: np.ndarray) -> np.ndarray | None:
    """Per row of a square, odd-sided structuring element centred on its middle, the half-width of
    its one run of set pixels centred on the middle column (-1 for an empty row); None when a row
    is not such a run (the row-run dilation does not apply)."""
    k = element.shape[0]
    if element.shape != (k, k) or k % 2 == 0:
        return None
    r = (k - 1) // 2
    half = np.full(k, -1, np.int64)
    for y in range(k):
        xs = np.flatnonzero(element[y])
        if xs.size == 0:
            continue
        a = r - int(xs[0])
        if xs.size != 2 * a + 1 or int(xs[-1]) != r + a:
            return None
        half[y] = a
    return half


def _cumulative_histogram(gray: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """The cumulative count of ``gray``'s (uint8) values 0..255 where ``mask`` is nonzero (all of
    them without one): ``out[v]`` pixels are <= v."""
    return np.cumsum(cv2.calcHist([gray], [0], mask, [256], [0, 256]).ravel().astype(np.int64))


def _percentile_u8(counts: np.ndarray, p: float) -> float:
    """``np.percentile(values, p)`` (its default, linear method), to the bit, from the cumulative
    histogram of the uint8 ``values`` (:func:`_cumulative_histogram`): the same virtual index
    ``(n - 1) p / 100`` and the same two-sided interpolation as numpy's, without the gather and
    the partition (the crop's stretch ran np.percentile on every frame)."""
    n = int(counts[-1])
    if n == 0:
        raise ValueError("percentile of no values")
    v = (n - 1) * (p / 100)

    def order(k: int) -> int:  # the k-th smallest value (0-based)
        return int(np.searchsorted(counts, k, side="right"))

    if v >= n - 1:
        return float(order(n - 1))
    if v < 0:
        return float(order(0))
    i = math.floor(v)
    a, b, t = order(i), order(i + 1), v - i
    d = b - a
    return float(b - d * (1 - t)) if t >= 0.5 else float(a + d * t)


class EdgeDetector:
    """Binary edge maps of RoI crops with the configured method (the SF model is loaded once)."""

    def __init__(self, config: EdgeConfig | None = None) -> None:
        self.config = config or EdgeConfig()
        self._sf = None
        self._fast: FastEdgeDetector | None = None
        self._element: np.ndarray | None = None  # the mask's structuring element, made on first use
        self._half: np.ndarray | None = None
        c = self.config
        if c.method == "sf":
            path = Path(c.model_path or "")
            model = validate_model(path)  # raises ModelError naming the field before OpenCV sees the file
            trees = c.sf_trees or model.options.numberOfTreesToEvaluate
            if trees > model.n_trees:
                raise ValueError(f"sf_trees = {trees} but {path} has only {model.n_trees} trees")
            stride = c.sf_stride or model.options.stride
            if stride % model.options.shrinkNumber:
                raise ValueError(f"sf_stride = {stride} is not a multiple of {path}'s shrinkNumber "
                                 f"{model.options.shrinkNumber}")
            as_is = trees == model.options.numberOfTreesToEvaluate and stride == model.options.stride
            model = model.with_trees_to_evaluate(trees).with_stride(stride)
            if c.sf_backend == "fast":
                side = c.work_size_px or 320  # crops are at most work_size_px on their longer side
                self._fast = FastEdgeDetector(model, side, side)
                self._fast.nms(self._fast(np.zeros((32, 32, 3), np.float32)), gate=0.0)  # load the kernels now
            elif as_is:
                self._sf = cv2.ximgproc.createStructuredEdgeDetection(str(path))
            else:  # OpenCV reads the trees to evaluate and the stride from the file
                with tempfile.TemporaryDirectory() as tmp:
                    p = save_model(model, Path(tmp) / "model.yml.gz")
                    self._sf = cv2.ximgproc.createStructuredEdgeDetection(str(p))

    @staticmethod
    def _rgb(image: np.ndarray) -> np.ndarray:
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0

    def edge_map(self, image: np.ndarray) -> np.ndarray:
        """Structured Forests edge map before NMS (``detectEdges``): ``(h, w)`` float32 in ~[0, 2]."""
        if self._fast is not None:
            return self._fast(self._rgb(image))
        if self._sf is None:
            raise RuntimeError("edge_map() needs method 'sf'")
        return self._sf.detectEdges(self._rgb(image))

    def strength(self, image: np.ndarray) -> np.ndarray:
        """Structured Forests edge strength after NMS: ``(h, w)`` float32 in ~[0, 1]."""
        c = self.config
        e = self.edge_map(image)
        if self._fast is not None:
            return self._fast.nms(e, r=c.nms_radius, s=c.nms_boundary, m=c.nms_multiplier)
        o = self._sf.computeOrientation(e)
        return self._sf.edgesNms(e, o, r=c.nms_radius, s=c.nms_boundary, m=c.nms_multiplier)

    def _sf_edges(self, image: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
        """``strength(image) > sf_threshold`` as 0 / 255, NMS only where it can matter; with ``keep``
        (uint8, 255 where wanted) the same map on those pixels, 0 elsewhere, the fast backend then
        running the forest and NMS only where those pixels need them."""
        c = self.config
        if self._fast is None:
            edges = (self.strength(image) > c.sf_threshold).astype(np.uint8) * 255
            return edges if keep is None else edges & keep
        # the forest and NMS only where a kept pixel needs them: the edge map exact within NMS's
        # reach of it (a boundary suppression, nms_boundary > 0, would read the borders: everywhere)
        region = keep if keep is not None and c.nms_boundary <= 0 else None
        e = self._fast(self._rgb(image), region, self._fast.nms_reach(c.nms_radius))
        nms = self._fast.nms(e, r=c.nms_radius, s=c.nms_boundary, m=c.nms_multiplier,
                             gate=c.sf_threshold if c.sf_threshold >= 0 else None, region=region)
        edges = (nms > c.sf_threshold).astype(np.uint8) * 255
        return edges if keep is None else edges & keep

    def canny_thresholds(self, gray: np.ndarray, region: np.ndarray | None = None) -> tuple[float, float]:
        """(low, high) Canny thresholds for a blurred grey crop, from the gradient statistics of
        the pixels where ``region`` (uint8/bool, the crop's shape) is set, or of all of them
        (see the module docstring)."""
        c = self.config
        if c.canny_low is not None and c.canny_high is not None:
            return float(c.canny_low), float(c.canny_high)
        gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
        # numpy's, not cv2.magnitude: OpenCV's SIMD magnitude is not correctly rounded and its result
        # depends on the arrays' alignment and OpenCV's thread count; a last-bit change in a percentile
        # below flips pixels at Canny's threshold, so a lockstep run gave other sidelines in another
        # process (docs/vision-real-world.md, "Bit for bit across processes"). Sobel of a uint8 crop is
        # integer-valued, so this sum is exact and the sqrt correctly rounded.
        mag = np.sqrt(gx * gx + gy * gy)
        if region is not None:
            inside = mag[region > 0]
            mag = inside if inside.size >= 64 else mag  # too few pixels for statistics: the crop's
        high = max(float(np.percentile(mag, c.canny_high_percentile)), c.canny_min_high)
        low = c.canny_low_ratio * high
        if c.canny_noise_k > 0:
            med = float(np.median(mag))
            high = max(high, c.canny_noise_k * med)
            low = min(high, max(low, 0.5 * c.canny_noise_k * med))
        return low, high

    def detect(self, image: np.ndarray, polygon: np.ndarray | None = None,
               bands: Sequence[Line] | None = None, noise: float | None = None,
               scale: float = 1.0) -> np.ndarray:
        """``(h, w)`` uint8 edge map (0 / 255) of a ``(h, w, 3)`` uint8 BGR crop, masked to the
        convex ``(N, 2)`` polygon (crop px; the runway's, or a hull around it) grown by
        ``mask_margin_px`` when one is given.

        ``noise``, ``scale``: the sensor noise of the crop's source pixels (:func:`noise_sigma`,
        ``Crop.noise_sigma``) and the crop's resize factor, for the forest's adaptive blur
        (:func:`adaptive_blur_sigma`); None: no adaptive blur.

        ``bands``: lines in crop px (the predicted sidelines); with ``sf_band_px`` > 0 and method
        "sf" the edges are kept only within ``sf_band_px`` of one of them (see the module docstring).
        Ignored otherwise."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"expected an (h, w, 3) uint8 BGR crop, got shape {image.shape} dtype {image.dtype}")
        c = self.config
        mask = self._mask(image.shape[:2], polygon) if polygon is not None else None
        stretched_from = image
        image = self.stretched(image, polygon, mask)
        if c.method == "canny":
            return self._canny_edges(image, mask)
        if min(image.shape[:2]) < 16:
            return np.zeros(image.shape[:2], np.uint8)
        forest_in = image
        if c.sf_blur_sigma > 0:
            forest_in = cv2.GaussianBlur(image, (5, 5), c.sf_blur_sigma)
        else:
            sigma = adaptive_blur_sigma(noise, scale, c)
            if sigma > 0:  # the kernel sized by OpenCV for sigma (a 5x5 one truncates above ~1.2)
                forest_in = cv2.GaussianBlur(image, (0, 0), sigma)
        keep = mask
        if bands and c.sf_band_px > 0:
            band = band_mask(image.shape[:2], bands, c.sf_band_px)
            keep = band if mask is None else mask & band
        edges = self._sf_edges(forest_in, keep)
        # only where the forest's input was degraded (stretched for low contrast, blurred for noise):
        # on a clean crop its own edges are the more precise (module docstring)
        degraded = image is not stretched_from or forest_in is not image
        if c.sf_snap_px > 0 and (degraded or c.sf_snap_always):
            edges = snap_edges(edges, self._canny_edges(image, mask), c.sf_snap_px)
        return edges

    def canny(self, gray: np.ndarray, region: np.ndarray | None = None) -> np.ndarray:
        """The pipeline's Canny (0 / 255) of a blurred grey crop: thresholds from the gradient
        statistics of ``region`` (see :meth:`canny_thresholds`), moved off ties
        (:func:`untied_l2_threshold`), L2 gradient. Unmasked."""
        lo, hi = self.canny_thresholds(gray, region)
        return cv2.Canny(gray, untied_l2_threshold(lo), untied_l2_threshold(hi), L2gradient=True)

    def _canny_edges(self, image: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        """Canny's 0 / 255 map of a (stretched) BGR crop, masked by ``mask`` when given."""
        c = self.config
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if c.blur_sigma > 0:
            gray = cv2.GaussianBlur(gray, (5, 5), c.blur_sigma)
        edges = self.canny(gray, mask if c.canny_stats == "roi" else None)
        if mask is not None:
            edges &= mask
        return edges

    def stretched(self, image: np.ndarray, polygon: np.ndarray | None = None,
                  mask: np.ndarray | None = None) -> np.ndarray:
        """The crop with its contrast stretched to ``min_span`` grey levels when it spans fewer (the
        statistics from inside the grown ``polygon`` when given); the same array when it spans enough.
        ``mask``: that grown polygon's mask (:meth:`_mask`) when the caller has it."""
        c = self.config
        if c.min_span <= 0:
            return image
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        counts = None
        if polygon is not None:
            if mask is None:
                mask = self._mask(gray.shape, polygon)
            counts = _cumulative_histogram(gray, mask)
            if counts[-1] < 64:
                counts = None
        if counts is None:
            counts = _cumulative_histogram(gray, None)
        lo, hi = (_percentile_u8(counts, p) for p in c.span_percentiles)
        span = hi - lo
        if span >= c.min_span:
            return image
        gain = min(c.max_gain, c.min_span / max(span, 1.0))
        mid = 0.5 * (lo + hi)
        out = (image.astype(np.float32) - mid) * gain + mid
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def _mask(self, shape: tuple[int, int], polygon: np.ndarray) -> np.ndarray:
        """The convex polygon grown by ``mask_margin_px``, 255 inside: ``cv2.dilate`` of the filled
        polygon by an ellipse, done by row runs (:mod:`vision._mask_kernels`, the same pixels)
        when the filled rows are single runs, as a convex polygon's are."""
        c = self.config
        mask = np.zeros(shape, np.uint8)
        cv2.fillConvexPoly(mask, np.round(polygon).astype(np.int32), 255)
        if c.mask_margin_px <= 0:
            return mask
        if self._element is None:
            k = 2 * c.mask_margin_px + 1
            self._element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
            self._half = _symmetric_half_widths(self._element) if _numba.HAVE_NUMBA else None
        if self._half is not None:
            lo = np.empty(shape[0], np.int64)
            hi = np.empty(shape[0], np.int64)
            if MK.row_runs(mask, lo, hi):
                out = np.zeros(shape, np.uint8)
                MK.dilate_runs(lo, hi, self._half, out)
                return out
        return cv2.dilate(mask, self._element)
