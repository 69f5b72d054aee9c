"""How well a reference bank's references match each other: the cross-match report.

Every reference is matched against every other one exactly as a live frame is matched against
the bank (:class:`vision.roi.RoiDetector`'s ratio test, homography fit and acceptance checks; the
bank's features were detected the same way a frame's are, so no image is needed): for the pair
(frame i, reference j) the ratio-test matches, the homography inliers, whether the result is
accepted (or why not), and the IoU of reference j's polygon carried into i with the polygon marked
on i. Per reference, the leave-one-out result is what the others as a bank would find in it (the
accepted pair with the most inliers). A reference no other one finds is either a view the bank
covers alone (fine at the ends of the approach) or a bad marking; a low IoU points at the corners.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from vision.geometry import polygon_iou
from vision.references import ReferenceBank
from vision.roi import _METHODS, RoiConfig, RoiDetector

__all__ = ["CrossMatch", "PairMatch", "cross_match"]


@dataclass(frozen=True)
class PairMatch:
    """Reference ``reference`` matched into reference ``frame``'s view."""

    frame: int
    reference: int
    matches: int
    inliers: int
    accepted: bool
    iou: float | None  # of the carried polygon with the marked one; None when no homography came out
    reason: str


@dataclass(frozen=True)
class CrossMatch:
    """Every ordered pair, and per reference the leave-one-out result (``best[i]``: the index of
    the accepted pair that would win for frame i, or None)."""

    names: tuple[str, ...]
    pairs: tuple[PairMatch, ...]
    best: tuple[int | None, ...]

    def leave_one_out(self, i: int) -> PairMatch | None:
        b = self.best[i]
        return None if b is None else self.pairs[b]

    @property
    def found(self) -> int:
        """References the others find (leave-one-out)."""
        return sum(b is not None for b in self.best)

    def as_dict(self) -> dict:
        refs = []
        for i, name in enumerate(self.names):
            p = self.leave_one_out(i)
            refs.append({"name": name, "found_by_others": p is not None,
                         "best_reference": None if p is None else self.names[p.reference],
                         "inliers": None if p is None else p.inliers,
                         "iou": None if p is None or p.iou is None else round(p.iou, 4)})
        return {"references": refs, "found": self.found, "count": len(self.names),
                "pairs": [dict(asdict(p), iou=None if p.iou is None else round(p.iou, 4),
                               frame_name=self.names[p.frame], reference_name=self.names[p.reference])
                          for p in self.pairs]}


def cross_match(bank: ReferenceBank, config: RoiConfig | None = None) -> CrossMatch:
    """Match each reference of ``bank`` against all the others (see the module docstring)."""
    if len(bank) < 2:
        raise ValueError(f"cross_match needs at least 2 references, the bank has {len(bank)}")
    det = RoiDetector(bank, config or RoiConfig())
    cfg = det.config
    pairs: list[PairMatch] = []
    best: list[int | None] = []
    for i, fr in enumerate(bank.references):
        h, w = fr.shape
        top: tuple[int, int] | None = None  # (inliers, pair index)
        for j, ref in enumerate(bank.references):
            if i == j:
                continue
            src, dst = det._match(fr.descriptors, fr.keypoints, ref.descriptors, ref.points)  # noqa: SLF001
            n = len(src)
            if n < cfg.min_inliers:
                pairs.append(PairMatch(i, j, n, 0, False, None, f"{n} ratio-test matches < {cfg.min_inliers}"))
                continue
            H, mask = cv2.findHomography(src, dst, _METHODS[cfg.method], cfg.reproj_threshold_px,
                                         maxIters=cfg.ransac_iters, confidence=cfg.confidence)
            n_in = int(mask.sum()) if H is not None and mask is not None else 0
            if H is None:
                pairs.append(PairMatch(i, j, n, 0, False, None, "homography fit failed"))
                continue
            roi, why = det.check_homography(H, j, n_in, n, w, h)
            poly = cv2.perspectiveTransform(ref.polygon.reshape(-1, 1, 2), H).reshape(4, 2)
            iou = polygon_iou(poly, fr.polygon) if np.all(np.isfinite(poly)) and roi is not None else None
            pairs.append(PairMatch(i, j, n, n_in, roi is not None, iou, why))
            if roi is not None and (top is None or n_in > top[0]):
                top = (n_in, len(pairs) - 1)
        best.append(None if top is None else top[1])
    return CrossMatch(tuple(r.name for r in bank.references), tuple(pairs), tuple(best))
