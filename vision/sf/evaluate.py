"""BSDS-style boundary evaluation: precision/recall over a threshold sweep, ODS and OIS.

Matching rule (a distance-transform approximation of BSDS's one-to-one ``correspondPixels``):
a predicted boundary pixel is a true positive if some ground-truth boundary pixel lies within
``tol_px`` (Euclidean); a ground-truth pixel is recalled if some predicted pixel lies within
``tol_px``. Matching is many-to-one, so it is a little more lenient than BSDS; soft maps are
thinned to 1 px after thresholding (as ``edgesEvalImg`` does with ``bwmorph thin``) so that thick
responses are not rewarded. Default tolerance: BSDS's ``maxDist = 0.0075`` of the image diagonal
(3 px at 320x240).

- ODS: one threshold for the whole set (counts summed over images, best F).
- OIS: the best threshold per image, counts summed at those thresholds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np
from scipy import ndimage
from skimage.morphology import thin


def boundaries(seg: np.ndarray) -> np.ndarray:
    """Pixels whose right or lower neighbour has another label: ``(H, W)`` bool, 1 px thin."""
    b = np.zeros(seg.shape, bool)
    b[:, :-1] |= seg[:, :-1] != seg[:, 1:]
    b[:-1, :] |= seg[:-1, :] != seg[1:, :]
    return b


def default_tolerance(shape: tuple[int, ...]) -> float:
    """BSDS's matching distance: 0.0075 x the image diagonal, in pixels."""
    return 0.0075 * float(np.hypot(shape[0], shape[1]))


def match_counts(pred: np.ndarray, gt: np.ndarray, tol_px: float) -> np.ndarray:
    """``[matched predictions, predictions, recalled gt, gt]`` for ``(H, W)`` bool maps.

    Returns ``(4,)`` int64.
    """
    n_pred, n_gt = int(pred.sum()), int(gt.sum())
    if n_pred == 0 or n_gt == 0:
        return np.array([0, n_pred, 0, n_gt], np.int64)
    d_gt = ndimage.distance_transform_edt(~gt)
    d_pred = ndimage.distance_transform_edt(~pred)
    return np.array([int((d_gt[pred] <= tol_px).sum()), n_pred,
                     int((d_pred[gt] <= tol_px).sum()), n_gt], np.int64)


def _f(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.nan_to_num(2 * p * r / (p + r))


def _pr(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(c[..., 1] > 0, c[..., 0] / np.maximum(c[..., 1], 1), 1.0)
        r = np.where(c[..., 3] > 0, c[..., 2] / np.maximum(c[..., 3], 1), 1.0)
    return p, r


@dataclass(frozen=True)
class EdgeEvaluation:
    """Sweep result. ``thresholds``, ``precision``, ``recall``, ``f``: ``(T,)`` (dataset level,
    i.e. the ODS curve); ``ods_*`` at the best fixed threshold; ``ois_*`` with a best threshold
    per image."""

    thresholds: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    f: np.ndarray
    ods_f: float
    ods_threshold: float
    ods_precision: float
    ods_recall: float
    ois_f: float
    ois_precision: float
    ois_recall: float

    def as_dict(self) -> dict:
        d = asdict(self)
        for k in ("thresholds", "precision", "recall", "f"):
            d[k] = [float(v) for v in d[k]]
        return d


def summarize(counts: np.ndarray, thresholds: np.ndarray) -> EdgeEvaluation:
    """ODS/OIS from per-image, per-threshold counts ``(N, T, 4)`` (see :func:`match_counts`)."""
    total = counts.sum(axis=0)
    p, r = _pr(total)
    f = _f(p, r)
    best = int(np.argmax(f))
    pi, ri = _pr(counts)
    per_image_best = np.argmax(_f(pi, ri), axis=1)
    ois = counts[np.arange(counts.shape[0]), per_image_best].sum(axis=0)
    op, orc = _pr(ois)
    return EdgeEvaluation(
        thresholds=np.asarray(thresholds, float), precision=p, recall=r, f=f,
        ods_f=float(f[best]), ods_threshold=float(thresholds[best]),
        ods_precision=float(p[best]), ods_recall=float(r[best]),
        ois_f=float(_f(op, orc)), ois_precision=float(op), ois_recall=float(orc),
    )


def sweep(
    binarize: Callable[[int, float], np.ndarray], gts: Sequence[np.ndarray],
    thresholds: np.ndarray, tol_px: float | None = None,
) -> EdgeEvaluation:
    """Generic sweep: ``binarize(image_index, threshold)`` gives an ``(H, W)`` bool boundary
    map; ``gts``: ``(H, W)`` bool ground-truth boundaries."""
    counts = np.zeros((len(gts), len(thresholds), 4), np.int64)
    for i, gt in enumerate(gts):
        tol = default_tolerance(gt.shape) if tol_px is None else tol_px
        for j, t in enumerate(thresholds):
            counts[i, j] = match_counts(binarize(i, float(t)), gt, tol)
    return summarize(counts, np.asarray(thresholds))


def evaluate_edge_maps(
    edge_maps: Sequence[np.ndarray], segmentations: Sequence[np.ndarray],
    thresholds: np.ndarray | None = None, tol_px: float | None = None, thin_maps: bool = True,
) -> EdgeEvaluation:
    """Evaluate soft edge maps (e.g. Structured Forests output) against segmentations.

    ``edge_maps``: ``(H, W)`` float; ``segmentations``: ``(H, W)`` int labels, whose label
    changes are the ground truth. ``thresholds`` default to 24 levels in (0, 1).
    """
    thr = np.linspace(0.04, 0.96, 24) if thresholds is None else np.asarray(thresholds)
    gts = [boundaries(s) for s in segmentations]

    def binarize(i: int, t: float) -> np.ndarray:
        b = edge_maps[i] >= t
        return thin(b) if thin_maps else b

    return sweep(binarize, gts, thr, tol_px)


def evaluate_canny(
    images: Sequence[np.ndarray], segmentations: Sequence[np.ndarray],
    high_thresholds: np.ndarray | None = None, low_ratio: float = 0.4,
    tol_px: float | None = None,
) -> EdgeEvaluation:
    """Canny with its best fixed thresholds found by a sweep of ``high`` (``low = low_ratio *
    high``) on grey uint8 versions of ``images`` (``(H, W, 3)`` RGB, float in [0, 1] or uint8).
    ``ods_threshold`` is then the best fixed ``high``."""
    highs = np.arange(20, 400, 20, dtype=float) if high_thresholds is None \
        else np.asarray(high_thresholds, float)
    greys = []
    for im in images:
        u8 = im if im.dtype == np.uint8 else np.clip(im * 255 + 0.5, 0, 255).astype(np.uint8)
        greys.append(cv2.cvtColor(u8, cv2.COLOR_RGB2GRAY))
    gts = [boundaries(s) for s in segmentations]

    def binarize(i: int, t: float) -> np.ndarray:
        return cv2.Canny(greys[i], low_ratio * t, t) > 0

    return sweep(binarize, gts, highs, tol_px)
