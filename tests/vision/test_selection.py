"""Sideline pair selection by geometry (vision.selection) on synthetic runways with distractors:
a centreline stronger than the sidelines, a paved shoulder, a turn pad, the view over the threshold."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_synth import Approach, Look, project, render, up_vector

from vision.edges import EdgeConfig, crop_roi
from vision.geometry import line_from_points, polygon_bbox
from vision.lines import LinesConfig
from vision.pipeline import PipelineConfig, VisionPipeline, roi_from_polygon
from vision.selection import Expectation, SelectionConfig, choose_pair, ground_widths_m, horizon_line
from vision.types import Line, Roi


def _ground_line(f, x_m: float, y0: float = 0.0, y1: float = 2000.0) -> Line:
    """The image of the ground line x = x_m (runway frame: x right, y along the runway)."""
    p = project(f.approach, f.intrinsics, np.array([[x_m, y0, 0.0], [x_m, y1, 0.0]]))
    return line_from_points(p[0], p[1])


def _box(f) -> np.ndarray:
    x, y, w, h = polygon_bbox(f.polygon, f.intrinsics.width, f.intrinsics.height)
    return np.array([[x, y + h], [x + w, y + h], [x + w, y], [x, y]], float)


def _choose(f, left, right, *, box: bool, telemetry: bool):
    """choose_pair on the frame's crop, with the expectation a pipeline would build."""
    poly = _box(f) if box else f.polygon
    roi = Roi(poly, polygon_bbox(poly, f.intrinsics.width, f.intrinsics.height))
    crop = crop_roi(f.image, roi, EdgeConfig())
    near, far = roi.centre_line
    v_ref = float((near[1] + far[1]) / 2)
    ex = Expectation(runway_width_m=f.approach.width_m)
    if not box:
        pl, pr = f.left, f.right  # the polygon's sides
        ex = Expectation(prior_left=pl, prior_right=pr, width_px=pr.u_at(v_ref) - pl.u_at(v_ref),
                         runway_width_m=f.approach.width_m)
    if telemetry:
        up = up_vector(f.approach)
        ex = Expectation(prior_left=ex.prior_left, prior_right=ex.prior_right, width_px=ex.width_px,
                         horizon=horizon_line(f.intrinsics.K, up), K=f.intrinsics.K, up_cam=up,
                         height_m=f.approach.height_m, runway_width_m=f.approach.width_m)
    v_near, v_far = float(poly[:2, 1].mean()), float(poly[2:, 1].mean())
    return choose_pair(left, right, crop, v_ref, v_near, v_far, ex, SelectionConfig()), v_ref


def _same(a: Line | None, b: Line, v: float, tol_px: float = 0.5) -> bool:
    return a is not None and abs(a.u_at(v) - b.u_at(v)) < tol_px and abs(a.theta - b.theta) < 1e-6


@pytest.mark.parametrize("box", [True, False], ids=["box", "polygon"])
@pytest.mark.parametrize("telemetry", [True, False], ids=["telemetry", "no-telemetry"])
def test_a_centreline_stronger_than_the_sidelines_is_not_chosen(box, telemetry) -> None:
    f = render(Approach(distance_m=500, lateral_m=4), look=Look(side_stripes=False, centreline="solid",
                                                                  centreline_width_m=3.0))
    c_l, c_r = _ground_line(f, -1.5, 60), _ground_line(f, 1.5, 60)  # the paint's two edges
    # Hough would give the paint more votes than either sideline
    choice, v = _choose(f, [(f.left, 50.0), (c_l, 90.0)], [(f.right, 50.0), (c_r, 90.0)], box=box,
                        telemetry=telemetry)
    assert _same(choice.left, f.left, v) and _same(choice.right, f.right, v), choice
    assert choice.rejected.get("runway on both sides", 0) >= 1


@pytest.mark.parametrize("box", [True, False], ids=["box", "polygon"])
@pytest.mark.parametrize("telemetry", [True, False], ids=["telemetry", "no-telemetry"])
def test_a_paved_shoulder_edge_is_not_taken_for_the_sideline(box, telemetry) -> None:
    a = Approach(distance_m=500, lateral_m=-6)
    f = render(a, look=Look(side_stripes=False, shoulder_m=9.0, shoulder_shade=0.5, grass_gain=1.3))
    hw = a.width_m / 2
    s_l, s_r = _ground_line(f, -hw - 9.0), _ground_line(f, hw + 9.0)  # shoulder/grass: the stronger edges
    choice, v = _choose(f, [(f.left, 40.0), (s_l, 80.0)], [(f.right, 40.0), (s_r, 80.0)], box=box,
                        telemetry=telemetry)
    assert _same(choice.left, f.left, v) and _same(choice.right, f.right, v), choice


def test_a_turn_pad_edge_beside_the_runway_is_not_chosen() -> None:
    a = Approach(distance_m=300, lateral_m=3)
    f = render(a, look=Look(pad_m=12.0, pad_length_m=400.0))
    pad = _ground_line(f, a.width_m / 2 + 12.0, 0.0, 400.0)
    # Only with telemetry (the metric width): without it the pad's edge bounds asphalt with no side
    # stripe inside, while the true sideline has the pad outside and its stripe inside, and the
    # pixel-width term alone does not outweigh that. A known gap, not covered here.
    for box, tel in ((True, True), (False, True)):
        choice, v = _choose(f, [(f.left, 60.0)], [(f.right, 40.0), (pad, 70.0)], box=box, telemetry=tel)
        assert _same(choice.right, f.right, v), (box, tel, choice)


def test_metric_widths_match_the_runway() -> None:
    a = Approach(distance_m=600, lateral_m=8, yaw_deg=2.0, roll_deg=3.0)
    f = render(a)
    hw = a.width_m / 2
    w = ground_widths_m([f.left, _ground_line(f, -hw - 10)], [f.right], f.intrinsics.K, up_vector(a), a.height_m)
    assert w[0, 0] == pytest.approx(a.width_m, rel=0.01)
    assert w[1, 0] == pytest.approx(a.width_m + 10, rel=0.01)
    h = horizon_line(f.intrinsics.K, up_vector(a))
    vp = project(a, f.intrinsics, np.array([[0.0, 1e7, 0.0]]))[0]  # a point far down the runway
    assert abs(h.distance(vp)) < 0.5


@pytest.mark.parametrize("rule, found", [("geometry", True), ("paper", False)])
def test_over_the_threshold_the_steep_sidelines_are_kept(rule, found) -> None:
    # 15 m above the threshold line's extension the sidelines lie 56 degrees from vertical: the
    # geometric gate keeps them, the paper's 45-degree rule (kept as an option) drops them.
    f = render(Approach(distance_m=100, glide_deg=8.5))
    assert math.degrees(abs(f.left.theta)) > 50 and math.degrees(abs(f.right.theta)) > 50
    cfg = PipelineConfig(runway_width_m=45.0, lines=LinesConfig(angle_rule=rule))
    d = VisionPipeline(cfg, None, f.intrinsics).process(f.image, f.telemetry, roi=roi_from_polygon(f.polygon, 640, 360))
    if not found:
        assert d.measured_left is None and d.measured_right is None
        return
    stripe_px = 6.0  # the 0.9 m side stripe is ~3 px wide here; the line found lies within it
    for m, t in ((d.measured_left, f.left), (d.measured_right, f.right)):
        assert m is not None
        assert abs(math.degrees(m.theta - t.theta)) < 1.5, (m, t)
        q = np.array([t.u_at(f.polygon[0, 1]), f.polygon[0, 1]])  # a truth point on the near row
        assert abs(m.distance(q)) < stripe_px


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="angle_rule"):
        LinesConfig(angle_rule="hough")
    with pytest.raises(ValueError, match="per_side"):
        SelectionConfig(per_side=0)
