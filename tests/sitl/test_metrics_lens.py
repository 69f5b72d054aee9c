"""Scoring detections from a distorted lens: rows whose lines are in the undistorted image are judged
against the truth drawn there (``<seg>_und_*``), the others against the camera's own image.

The truth is real (``scenes.truth.runway_truth`` through ``truth_row``), the detections real
``vision.types.Detection`` rows (``as_record()``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes.geometry import approach_pose
from scenes.truth import runway_truth
from scenes.types import CameraIntrinsics, RunwayGeometry
from sitl.bridges.frames import SEGMENTS, TRUTH_COLUMNS, truth_row
from sitl.evaluation import metrics as m
from vision.types import Detection, Line, Sideline, Status

RWY = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)  # EGFD 17, as the scenes tests have it
# a strong fisheye: equidistant, 150 deg across 640 px; 80 m before the threshold and 40 m right of the
# centreline, looking 20 deg left of the runway, the sidelines sweep through the curved part of the view
FISHEYE = CameraIntrinsics.from_fov(640, 480, 150.0, model="fisheye")
POSE = approach_pose(RWY, 80.0, 6.0, lateral_m=40.0, yaw_offset_deg=-20.0, pitch_deg=-15.0)
W, H = FISHEYE.width, FISHEYE.height


def line_through(seg: np.ndarray) -> Line:
    (u0, v0), (u1, v1) = seg
    theta = math.atan2(v1 - v0, u1 - u0) + math.pi / 2
    return Line.canonical(u0 * math.cos(theta) + v0 * math.sin(theta), theta)


def truth_table(truths) -> dict[str, list]:
    cols: dict[str, list] = {c: [] for c in TRUTH_COLUMNS}
    for i, t in enumerate(truths):
        row = {"frame": i, "time_s": 0.1 * i, **truth_row(t)}
        for c in TRUTH_COLUMNS:
            cols[c].append(row[c])
    return cols


def det_row(i: int, left: Line, right: Line, undistorted: bool) -> dict:
    rec = Detection(i, Status.TRACKING, 0.9, left=Sideline(left), right=Sideline(right),
                    undistorted=undistorted).as_record()
    rec["frame"] = i
    return rec


def table(rows: list[dict]) -> dict[str, list]:
    return {k: [r.get(k) for r in rows] for k in rows[0]}


@pytest.fixture(scope="module")
def truth():
    t = runway_truth(RWY, POSE, FISHEYE)
    assert t.left_sideline_und_px is not None and t.right_sideline_und_px is not None
    return t


def test_truth_row_has_undistorted_columns_nan_for_a_pinhole(truth) -> None:
    row = truth_row(truth)
    for seg in SEGMENTS:
        und = getattr(truth, f"{seg}_und_px")
        np.testing.assert_array_equal([row[f"{seg}_und_{e}"] for e in ("u0", "v0", "u1", "v1")],
                                      np.asarray(und).reshape(4))
    pin = CameraIntrinsics.from_fov(640, 480, 90.0)
    prow = truth_row(runway_truth(RWY, approach_pose(RWY, 600.0, 6.0), pin))
    assert all(math.isnan(prow[f"{seg}_und_{e}"]) for seg in SEGMENTS for e in ("u0", "v0", "u1", "v1"))
    assert math.isfinite(prow["left_sideline_u0"])
    # the columns are added after the others (a pinhole table's earlier columns are as they were)
    assert TRUTH_COLUMNS[-12:] == tuple(f"{seg}_und_{e}" for seg in SEGMENTS for e in ("u0", "v0", "u1", "v1"))


def test_undistorted_detection_scores_against_the_undistorted_truth(truth) -> None:
    """Lines through the undistorted truth are correct when the row says so; the very same lines,
    scored as if they were in the camera's image, miss the distorted truth by far."""
    left, right = line_through(truth.left_sideline_und_px), line_through(truth.right_sideline_und_px)
    tru = truth_table([truth, truth])
    dets = table([det_row(0, left, right, undistorted=True), det_row(1, left, right, undistorted=False)])
    fm = m.frame_metrics(dets, tru, W, H)
    assert list(fm["undistorted"]) == [True, False]
    tau = m.Tolerance().pixels(W, H)
    for s in ("left", "right"):
        assert fm[f"{s}_correct"][0] and fm[f"{s}_side_ok"][0]
        assert fm[f"{s}_max_dist_px"][0] < 1e-6 and fm[f"{s}_angle_err_deg"][0] < 1e-4
    # the distorted truth's ends are far off those lines on a strong fisheye
    assert not fm["left_correct"][1] and not fm["right_correct"][1]
    worst = max(fm["left_max_dist_px"][1], fm["right_max_dist_px"][1])
    assert worst > 3 * tau, worst
    acc = m.sideline_accuracy({k: v[:1] for k, v in fm.items()}), m.sideline_accuracy({k: v[1:] for k, v in fm.items()})
    assert acc == (100.0, 0.0)


def test_distorted_rows_keep_their_scores(truth) -> None:
    """A detection fitted in the camera's own image (undistort off) is still judged there: lines
    through the distorted truth's ends are correct in position."""
    left, right = line_through(truth.left_sideline_px), line_through(truth.right_sideline_px)
    fm = m.frame_metrics(table([det_row(0, left, right, undistorted=False)]), truth_table([truth]), W, H)
    assert fm["left_max_dist_px"][0] < 1e-6 and fm["right_max_dist_px"][0] < 1e-6
    assert fm["left_correct"][0] and fm["right_correct"][0]


def test_undistorted_rows_on_a_pinhole_truth_use_its_own_segments() -> None:
    """A pinhole's undistorted image is its image: the NaN ``_und`` columns fall back on the segments."""
    pin = CameraIntrinsics.from_fov(640, 480, 90.0)
    t = runway_truth(RWY, approach_pose(RWY, 600.0, 6.0), pin)
    left, right = line_through(t.left_sideline_px), line_through(t.right_sideline_px)
    fm = m.frame_metrics(table([det_row(0, left, right, undistorted=True)]), truth_table([t]), W, H)
    assert fm["left_correct"][0] and fm["right_correct"][0]


def test_undistorted_rows_need_undistorted_truth_columns(truth) -> None:
    left, right = line_through(truth.left_sideline_und_px), line_through(truth.right_sideline_und_px)
    old = {k: v for k, v in truth_table([truth]).items() if "_und_" not in k}
    with pytest.raises(ValueError, match="left_sideline_und_u0"):
        m.frame_metrics(table([det_row(0, left, right, undistorted=True)]), old, W, H)
    # rows fitted in the camera's image score on such a table as before
    fm = m.frame_metrics(table([det_row(0, left, right, undistorted=False)]), old, W, H)
    assert fm["left_gt"][0] and fm["right_gt"][0]
