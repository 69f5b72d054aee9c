"""sitl.evaluation.metrics on hand-made truth and detection tables whose right answers are known.

Detections are real ``vision.types.Detection`` objects turned into rows by ``as_record()``, and
the truth tables have exactly ``sitl.bridges.frames.TRUTH_COLUMNS``, so a renamed column breaks these tests.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sitl.bridges.frames import TRUTH_COLUMNS
from sitl.evaluation import metrics as m
from vision.types import Detection, Line, Sideline, Status

W, H = 1280, 720
LEFT = ((500.0, 700.0), (620.0, 300.0))
RIGHT = ((780.0, 700.0), (660.0, 300.0))
CENTRE = ((640.0, 700.0), (640.0, 300.0))


def line_through(p0: tuple[float, float], p1: tuple[float, float], shift_px: float = 0.0,
                 rotate_deg: float = 0.0) -> Line:
    """The line through p0 and p1, moved ``shift_px`` along its normal and turned about the midpoint."""
    (u0, v0), (u1, v1) = p0, p1
    a = math.atan2(v1 - v0, u1 - u0) + math.radians(rotate_deg)
    mu, mv = (u0 + u1) / 2, (v0 + v1) / 2
    theta = a + math.pi / 2  # the normal
    r = mu * math.cos(theta) + mv * math.sin(theta) + shift_px
    return Line.canonical(r, theta)


def truth_table(n: int, visible: list[bool] | None = None, right_visible: list[bool] | None = None,
                dt: float = 0.1) -> dict[str, list]:
    visible = visible if visible is not None else [True] * n
    right_visible = right_visible if right_visible is not None else visible
    cols: dict[str, list] = {c: [math.nan] * n for c in TRUTH_COLUMNS}
    for i in range(n):
        cols["frame"][i] = i
        cols["time_s"][i] = round(i * dt, 6)
        cols["visible_fraction"][i] = 0.8 if visible[i] else 0.0
        cols["cross_track_m"][i] = 1.0
        cols["occluded"][i] = False
        cols["corners_in_front"][i] = True
        segs = {"left_sideline": LEFT if visible[i] else None,
                "right_sideline": RIGHT if right_visible[i] else None,
                "centreline": CENTRE if visible[i] else None}
        for seg, pts in segs.items():
            if pts is not None:
                (u0, v0), (u1, v1) = pts
                for end, val in zip(("u0", "v0", "u1", "v1"), (u0, v0, u1, v1), strict=True):
                    cols[f"{seg}_{end}"][i] = val
    assert tuple(cols) == TRUTH_COLUMNS
    return cols


def det(i: int, left: Line | None, right: Line | None, status: Status = Status.TRACKING, **kw) -> dict:
    return Detection(i, status, 0.9, left=Sideline(left) if left else None,
                     right=Sideline(right) if right else None, **kw).as_record()


def table(rows: list[dict]) -> dict[str, list]:
    names = sorted({k for r in rows for k in r})
    return {k: [r.get(k) for r in rows] for k in names}


def perfect(i: int, **kw) -> dict:
    return det(i, line_through(*LEFT), line_through(*RIGHT), **kw)


def test_perfect_detection_scores_100_percent() -> None:
    v = m.vision_metrics(table([perfect(i) for i in range(4)]), truth_table(4), W, H)
    assert v["accuracy_pct"] == pytest.approx(100.0)
    assert v["f1"] == pytest.approx(1.0)
    assert v["predictions"] == 8 and v["correct"] == 8 and v["truth_segments"] == 8
    assert v["sides"]["left"]["endpoint_dist_px"]["max_abs"] < 1e-6
    assert v["sides"]["right"]["angle_err_deg"]["max_abs"] < 1e-4
    assert v["detection_rate"] == 1.0 and v["false_detections"] == 0
    assert v["tolerance"]["tau_px"] == pytest.approx(0.01 * math.hypot(W, H), abs=1e-3)


def test_swapped_sides_are_counted_wrong_by_the_side_test() -> None:
    swapped = det(0, line_through(*RIGHT), line_through(*LEFT))
    fm = m.frame_metrics(table([swapped]), truth_table(1), W, H, m.Tolerance(px=500.0, angle_deg=90.0))
    # Even with tolerances so loose that position and angle would pass, the side test fails them.
    assert not fm["left_side_ok"][0] and not fm["right_side_ok"][0]
    assert not fm["left_correct"][0] and not fm["right_correct"][0]
    assert m.sideline_accuracy(fm) == 0.0
    v = m.vision_metrics(table([swapped]), truth_table(1), W, H)
    assert v["sides"]["left"]["wrong_side"] == 1 and v["accuracy_pct"] == 0.0 and v["f1"] == 0.0


@pytest.mark.parametrize(("tol", "expected"), [
    (m.Tolerance(px=6.0), 100.0),
    (m.Tolerance(px=4.0), 0.0),
    (m.Tolerance(), 100.0),  # 1 % of the diagonal: 14.7 px
    (m.Tolerance(diag_frac=0.003), 0.0),  # 4.4 px
])
def test_five_pixel_offset_inside_and_outside_the_tolerance(tol: m.Tolerance, expected: float) -> None:
    rows = [det(0, line_through(*LEFT, shift_px=5.0), line_through(*RIGHT, shift_px=-5.0))]
    fm = m.frame_metrics(table(rows), truth_table(1), W, H, tol)
    assert fm["left_dist_px"][0] == pytest.approx(5.0, abs=1e-6)
    assert fm["right_max_dist_px"][0] == pytest.approx(5.0, abs=1e-6)
    assert m.sideline_accuracy(fm) == pytest.approx(expected)


def test_angle_tolerance() -> None:
    rows = [det(0, line_through(*LEFT, rotate_deg=5.0), line_through(*RIGHT))]
    loose = m.frame_metrics(table(rows), truth_table(1), W, H, m.Tolerance(px=50.0, angle_deg=10.0))
    tight = m.frame_metrics(table(rows), truth_table(1), W, H, m.Tolerance(px=50.0, angle_deg=3.0))
    assert loose["left_angle_err_deg"][0] == pytest.approx(5.0, abs=1e-6)
    assert loose["left_correct"][0] and not tight["left_correct"][0]
    assert m.sideline_accuracy(tight) == pytest.approx(50.0)


def test_missing_detections_lower_f1_and_detection_rate_not_accuracy() -> None:
    # Frame 0 perfect, frame 1 only the left sideline, frame 2 lost, frame 3 has no detection row.
    rows = [perfect(0), det(1, line_through(*LEFT), None), det(2, None, None, Status.LOST)]
    v = m.vision_metrics(table(rows), truth_table(4), W, H)
    assert v["accuracy_pct"] == pytest.approx(100.0)  # the paper's: over predictions only
    assert v["predictions"] == 3 and v["truth_segments"] == 8
    assert v["f1"] == pytest.approx(2 * 3 / (8 + 3))
    assert v["detection_rate"] == pytest.approx(0.5)  # frames 0, 1 found out of 4 in view
    assert v["frames_with_detection_row"] == 3


def test_f1_with_extra_and_missing_segments() -> None:
    # Frame 2 has no right sideline in view, yet one is predicted there (extra); frame 1 misses it.
    truth = truth_table(3, right_visible=[True, True, False])
    rows = [perfect(0), det(1, line_through(*LEFT), None), perfect(2)]
    v = m.vision_metrics(table(rows), truth, W, H)
    # Ng = 2 + 2 + 1, Nt = 2 + 1 + 2, Nc = 2 + 1 + 1
    assert (v["truth_segments"], v["predictions"], v["correct"]) == (5, 5, 4)
    assert v["f1"] == pytest.approx(0.8)
    assert v["accuracy_pct"] == pytest.approx(80.0)


def test_false_detections_on_frames_without_runway() -> None:
    truth = truth_table(5, visible=[False, False, True, True, False])
    rows = [perfect(0), det(1, None, None, Status.LOST), perfect(2), perfect(3), perfect(4, status=Status.DETECTING)]
    v = m.vision_metrics(table(rows), truth, W, H)
    assert v["frames_no_runway"] == 3
    assert v["false_detections"] == 2  # frames 0 and 4 claim a runway; frame 1 is rightly lost
    assert v["false_sidelines"] == 4
    assert v["accuracy_pct"] == pytest.approx(100.0 * 4 / 8)
    fm = m.frame_metrics(table(rows), truth, W, H)
    assert fm["false_detection"].tolist() == [True, False, False, False, True]


def test_time_to_first_detection() -> None:
    truth = truth_table(6, visible=[False, False, True, True, True, True])
    rows = [det(0, None, None, Status.LOST), det(1, None, None, Status.LOST), det(2, None, None, Status.LOST),
            det(3, None, None, Status.COASTING), perfect(4, status=Status.DETECTING), perfect(5)]
    v = m.vision_metrics(table(rows), truth, W, H)
    assert v["first_detection_time_s"] == pytest.approx(0.4)
    assert v["time_to_first_detection_s"] == pytest.approx(0.2)
    assert v["detection_rate"] == pytest.approx(0.5)


def test_cross_track_and_heading_errors() -> None:
    truth = truth_table(3)
    traj = {"time_s": [0.0, 0.2], "heading_deg": [350.0, 10.0]}
    truth["heading_error_deg"] = m.true_heading_error_deg(truth["time_s"], traj, runway_heading_deg=0.0).tolist()
    assert truth["heading_error_deg"] == pytest.approx([-10.0, 0.0, 10.0])  # across north, no 360 jump
    rows = [perfect(i, lateral_offset_m=1.5, heading_error_deg=h) for i, h in enumerate((-9.0, 0.0, 12.0))]
    v = m.vision_metrics(table(rows), truth, W, H)
    assert v["cross_track_err_m"]["mean"] == pytest.approx(0.5)
    assert v["heading_err_deg"]["max_abs"] == pytest.approx(2.0)
    assert v["heading_err_deg"]["mean"] == pytest.approx(1.0)


def test_stage_latency_median_and_p95() -> None:
    rows = [perfect(i, timings_ms={"total": 100.0 if i == 19 else 1.0, "edges": 2.0}) for i in range(20)]
    rows[0] = perfect(0, timings_ms={"total": 1.0})  # a frame that skipped a stage
    lat = m.stage_latency(table(rows))
    assert lat["total"]["median_ms"] == pytest.approx(1.0)
    assert lat["total"]["p95_ms"] == pytest.approx(1.0 + 0.05 * 99.0)  # linear between the 19th and 20th
    assert lat["edges"]["n"] == 19


def test_measured_lines_are_scored_separately() -> None:
    rec = Detection(0, Status.TRACKING, 0.9, left=Sideline(line_through(*LEFT)), right=Sideline(line_through(*RIGHT)),
                    measured_left=line_through(*LEFT, shift_px=30.0), measured_right=None).as_record()
    filtered = m.vision_metrics(table([rec]), truth_table(1), W, H)
    measured = m.vision_metrics(table([rec]), truth_table(1), W, H, lines="measured_")
    assert filtered["accuracy_pct"] == 100.0
    assert measured["predictions"] == 1 and measured["accuracy_pct"] == 0.0


def test_dataframe_input_matches_dict_input() -> None:
    rows = [perfect(0), det(1, line_through(*LEFT, shift_px=20.0), None)]
    a = m.vision_metrics(table(rows), truth_table(2), W, H)
    b = m.vision_metrics(pd.DataFrame(rows), pd.DataFrame(truth_table(2)), W, H)
    assert a == b and a["accuracy_pct"] == pytest.approx(200.0 / 3)


def test_bad_input_names_what_it_got() -> None:
    with pytest.raises(ValueError, match="frame"):
        m.frame_metrics(table([perfect(0)]), {"time_s": [0.0]}, W, H)
    with pytest.raises(ValueError, match="repeated frame_index"):
        m.frame_metrics(table([perfect(0), perfect(0)]), truth_table(1), W, H)
    with pytest.raises(ValueError, match="px"):
        m.Tolerance(px=-1.0)
    with pytest.raises(TypeError, match="list"):
        m.as_columns([1, 2])


def test_join_prefers_the_camera_frame_column() -> None:
    # The pipeline numbered its frames from 0, but they are camera frames 3 and 4; a "no frame"
    # coast step between them has no camera frame at all.
    rows = [perfect(0, timings_ms={"total": 30.0}), det(1, None, None, Status.COASTING, timings_ms={"total": 0.1}),
            perfect(2, timings_ms={"total": 40.0})]
    for r, frame in zip(rows, (3, None, 4), strict=True):
        r["frame"] = frame
    fm = m.frame_metrics(table(rows), truth_table(5), W, H)
    assert fm["status"].tolist() == ["", "", "", "tracking", "tracking"]
    v = m.vision_metrics(table(rows), truth_table(5), W, H)
    assert v["unscored_detections"] == 1 and v["predictions"] == 4 and v["accuracy_pct"] == 100.0
    assert v["latency_ms"]["total"] == {"median_ms": 35.0, "p95_ms": pytest.approx(39.5), "n": 2}  # camera frames


def test_unscored_detections_are_counted() -> None:
    v = m.vision_metrics(table([perfect(0), perfect(7)]), truth_table(1), W, H)
    assert v["unscored_detections"] == 1 and v["predictions"] == 2


def test_flight_metrics_from_a_result() -> None:
    result = {"outcome": "landed", "passed": False, "go_around": None,
              "touchdown": {"along_track_m": 120.5, "cross_track_m": -0.4, "sink_rate_m_s": 3.4},
              "criteria": [{"name": "outcome", "passed": True}, {"name": "max_sink_rate", "passed": False}]}
    f = m.flight_metrics(result)
    assert (f["decision"], f["touchdown_along_m"], f["sink_rate_m_s"]) == ("land", 120.5, 3.4)
    assert f["failed_criteria"] == ["max_sink_rate"] and f["passed"] is False
    ga = m.flight_metrics({"outcome": "timeout", "go_around": {"height_m": 30.0}, "passed": True,
                           "vision": {"decision": {"action": "abort", "height_m": 30.0}}})
    assert ga["decision"] == "go-around" and ga["go_around_height_m"] == 30.0 and ga["touchdown_along_m"] is None
    assert ga["vision_decision"] == "abort" and f["vision_decision"] is None


def test_frame_metrics_columns_have_one_row_per_truth_frame() -> None:
    fm = m.frame_metrics(table([perfect(1)]), truth_table(3), W, H)
    assert all(len(v) == 3 for v in fm.values())
    assert fm["status"].tolist() == ["", "tracking", ""]
    assert np.isnan(fm["left_dist_px"][0]) and fm["left_dist_px"][1] < 1e-6


def test_by_distance_counts_each_frames_sidelines_in_its_band() -> None:
    # five frames: past the threshold, two at 100-200 m, one at 650 m, one with no distance
    fm = {"left_gt": np.array([1, 1, 1, 1, 1], bool), "right_gt": np.array([1, 1, 0, 1, 1], bool),
          "left_pred": np.array([0, 1, 1, 1, 1], bool), "right_pred": np.array([0, 1, 0, 0, 1], bool),
          "left_correct": np.array([0, 1, 0, 1, 1], bool), "right_correct": np.array([0, 1, 0, 0, 1], bool)}
    bands = {b["band"]: b for b in m.by_distance(fm, np.array([-40.0, 120.0, 180.0, 650.0, np.nan]))}
    assert list(bands) == m.band_labels() and list(bands)[0] == "past the threshold"
    assert bands["past the threshold"] == {"band": "past the threshold", "frames": 1, "truths": 2,
                                           "predictions": 0, "correct": 0}
    assert (bands["0-300 m"]["frames"], bands["0-300 m"]["truths"], bands["0-300 m"]["predictions"],
            bands["0-300 m"]["correct"]) == (2, 3, 3, 2)
    assert (bands["600-900 m"]["truths"], bands["600-900 m"]["correct"]) == (2, 1)
    assert sum(b["frames"] for b in bands.values()) == 4  # the frame without a distance is in none
