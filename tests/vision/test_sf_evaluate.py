"""Boundary precision/recall, ODS/OIS, for soft maps and Canny."""

from __future__ import annotations

import numpy as np

from vision.sf import evaluate as E
from vision.sf import synthetic


def _square_seg() -> np.ndarray:
    seg = np.zeros((60, 80), np.int32)
    seg[15:45, 20:60] = 1
    return seg


def test_match_counts_tolerance() -> None:
    gt = E.boundaries(_square_seg())
    shifted = np.roll(gt, 2, axis=1)
    c = E.match_counts(shifted, gt, tol_px=3.0)
    assert c[0] == c[1] and c[2] == c[3]  # within tolerance: perfect
    c = E.match_counts(shifted, gt, tol_px=1.0)
    assert c[0] < c[1] and c[2] < c[3]
    assert E.match_counts(np.zeros_like(gt), gt, 3.0)[2] == 0


def test_soft_map_sweep() -> None:
    seg = _square_seg()
    gt = E.boundaries(seg).astype(np.float32)
    rng = np.random.default_rng(0)
    noisy = np.clip(0.8 * gt + rng.uniform(0, 0.5, gt.shape).astype(np.float32), 0, 1)
    ev = E.evaluate_edge_maps([gt, noisy], [seg, seg])
    assert ev.ois_f >= ev.ods_f - 1e-12
    assert ev.ods_f > 0.9
    assert 0.5 < ev.ods_threshold  # the noise sits below 0.5
    exact = E.evaluate_edge_maps([gt], [seg], thin_maps=False)
    assert exact.ods_f == 1.0 and exact.ois_f == 1.0
    # thinning drops redundant corner pixels; a 1.5 px tolerance recalls them
    assert E.evaluate_edge_maps([gt], [seg], tol_px=1.5).ods_f == 1.0
    # a low threshold keeps the noise: precision rises with the threshold on the noisy map
    ev2 = E.evaluate_edge_maps([noisy], [seg])
    assert ev2.precision[0] < 0.5 < ev2.precision[-1]


def test_canny_sweep() -> None:
    images, segs = synthetic.shapes_dataset(seed=3, n=2)
    ev = E.evaluate_canny(images, segs)
    assert 0.3 < ev.ods_f <= 1.0
    assert ev.ods_threshold in set(np.arange(20, 400, 20).astype(float))
    assert ev.as_dict()["ods_f"] == ev.ods_f
