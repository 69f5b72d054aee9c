"""The vision seat's ground-truth RoI (vision.roi_source: truth)."""

from __future__ import annotations

import numpy as np

from scenes.truth import RunwayTruth
from sitl.bridges.vision_seat import truth_roi


def _truth(left, right) -> RunwayTruth:
    nan = float("nan")
    return RunwayTruth(np.full((4, 2), nan), True, None if left is None else np.array(left, float),
                       None if right is None else np.array(right, float), None, 1.0, 1.0, False,
                       *([nan] * 8))


def test_truth_roi_is_the_true_sidelines_polygon():
    t = _truth([[300, 350], [318, 200]], [[420, 350], [330, 200]])
    roi = truth_roi(t, 640, 360)
    assert roi is not None
    assert np.allclose(roi.polygon, [[300, 350], [420, 350], [330, 200], [318, 200]])


def test_no_truth_roi_without_both_sidelines_or_outside_the_frame():
    assert truth_roi(_truth(None, [[420, 350], [330, 200]]), 640, 360) is None
    assert truth_roi(_truth([[-900, 900], [-800, 700]], [[-700, 900], [-750, 700]]), 640, 360) is None
