"""Hough sidelines on synthetic approach frames with exact truth; line geometry helpers."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from vision_synth import Approach, render

from vision.edges import EdgeConfig, EdgeDetector, crop_roi
from vision.geometry import clip_line_to_box, intersect, line_from_points, line_to_frame, polygon_bbox
from vision.lines import LinesConfig, candidate_limit_deg, find_sidelines, hough_lines, merge_lines, side_of
from vision.types import Line, Roi

POSES = [
    (Approach(distance_m=600, lateral_m=10, yaw_deg=2.0), 640, 360),
    (Approach(distance_m=400, lateral_m=-12, yaw_deg=-1.0, roll_deg=4.0), 1280, 720),
    (Approach(distance_m=1000, glide_deg=4.0), 1280, 720),
]


def _measure(f, w: int, h: int, cfg: LinesConfig | None = None):
    roi = Roi(f.polygon, polygon_bbox(f.polygon, w, h))
    ecfg = EdgeConfig()
    crop = crop_roi(f.image, roi, ecfg)
    edges = EdgeDetector(ecfg).detect(crop.image, crop.polygon)
    return find_sidelines(edges, crop, roi, cfg or LinesConfig()), roi


@pytest.mark.parametrize("pose", POSES, ids=["600m-640", "400m-roll-1280", "1000m-1280"])
def test_sidelines_within_three_px_and_one_degree_of_truth(pose) -> None:
    # The truth is the pavement edge; its 0.9 m white side stripe is up to 2.5 px wide at the
    # threshold at 400 m (1280x720), and the edge found lies within it.
    a, w, h = pose
    f = render(a, w, h)
    m, roi = _measure(f, w, h)
    assert m.left is not None and m.right is not None
    for meas, truth in ((m.left, f.left), (m.right, f.right)):
        # distance between the lines along the runway's extent in the image (near and far rows)
        for v in (f.polygon[0, 1], f.polygon[3, 1], m.v_ref):
            assert abs(meas.u_at(v) - truth.u_at(v)) < 3.0, (v, meas, truth)
        assert abs(math.degrees(meas.theta - truth.theta)) < 1.0
    # association: every line given a side lies on that side of the centre line
    near, far = roi.centre_line
    tol = math.radians(LinesConfig().select.angle_tol_deg)
    for hl in m.lines:
        # the geometric gate: every kept line within the tolerance of its side's prior (the polygon's side)
        prior = f.left if side_of(hl.line, near, far, m.v_ref) < 0 else f.right
        assert abs(hl.line.theta - prior.theta) <= tol + 1e-9
        if hl.side:
            assert side_of(hl.line, near, far, m.v_ref) == hl.side
    assert sum(hl.side == -1 for hl in m.lines) >= 1 and sum(hl.side == 1 for hl in m.lines) >= 1


def test_left_and_right_not_swapped_under_roll_and_yaw() -> None:
    f = render(Approach(distance_m=500, lateral_m=-20, yaw_deg=-3.0, roll_deg=-5.0), 640, 360)
    m, _ = _measure(f, 640, 360)
    v = m.v_ref
    assert m.left.u_at(v) < m.right.u_at(v)
    assert abs(m.left.u_at(v) - f.left.u_at(v)) < 2.5 and abs(m.right.u_at(v) - f.right.u_at(v)) < 2.5


def test_horizontal_lines_are_dropped() -> None:
    img = np.zeros((200, 200), np.uint8)
    cv2.line(img, (10, 100), (190, 104), 255, 1)  # near-horizontal: the threshold bar, a field edge
    cv2.line(img, (45, 190), (82, 10), 255, 1)  # near-vertical, near the polygon's left side
    crop_poly = np.array([[40, 190], [160, 190], [120, 10], [80, 10]], float)
    from vision.edges import Crop
    crop = Crop(np.zeros((200, 200, 3), np.uint8), (0.0, 0.0), 1.0, crop_poly)
    roi = Roi(crop_poly, (0, 0, 200, 200))
    m = find_sidelines(img, crop, roi, LinesConfig(min_votes=40, votes_frac=0.2))
    assert m.lines and all(abs(hl.line.theta) <= math.radians(45) for hl in m.lines)
    assert m.left is not None and m.right is None
    assert abs(m.left.u_at(100) - 63.5) < 1.5


def test_horizontal_edges_do_not_crowd_the_sidelines_out_of_the_strongest_lines() -> None:
    """Close to the threshold a crop holds many long near-horizontal edges (threshold bar and
    markings, the runway's end, the horizon): stronger than the sidelines, they used to fill all
    ``max_lines`` places, and no angle rule accepts them."""
    img = np.zeros((240, 320), np.uint8)
    for y in (18, 31, 47, 66, 80, 101, 117, 139, 152, 176, 190, 214):  # 320 votes each
        cv2.line(img, (0, y), (319, y + 2), 255, 1)
    cv2.line(img, (60, 235), (140, 20), 255, 1)  # the sidelines: ~215 px long
    cv2.line(img, (280, 235), (190, 20), 255, 1)
    for rule in ("geometry", "paper"):
        cfg = LinesConfig(angle_rule=rule, max_lines=8)
        lines = hough_lines(img, 60, cfg)
        assert lines and all(min(t, math.pi - t) <= math.radians(candidate_limit_deg(cfg)) + 1e-9 for _, t, _ in lines)
        steep = [Line.canonical(r, t) for r, t, _ in lines if min(t, math.pi - t) < math.radians(40)]
        assert any(ln.theta > 0.3 for ln in steep) and any(ln.theta < -0.3 for ln in steep)  # both sidelines


def test_merge_is_vote_weighted() -> None:
    a = line_from_points(np.array([100.0, 300]), np.array([120.0, 100]))
    b = line_from_points(np.array([110.0, 300]), np.array([130.0, 100]))
    m = merge_lines([(a, 3.0), (b, 1.0)], v_ref=200)
    assert m.u_at(200) == pytest.approx(0.75 * a.u_at(200) + 0.25 * b.u_at(200))
    assert merge_lines([], 0) is None


def test_line_geometry_round_trips() -> None:
    ln = line_from_points(np.array([10.0, 200.0]), np.array([40.0, 20.0]))
    assert abs(ln.theta) < math.pi / 2 and ln.distance(np.array([25.0, 110.0])) == pytest.approx(0, abs=1e-9)
    same = Line.canonical(-ln.r, ln.theta + math.pi)  # the same line, other representation
    assert same.r == pytest.approx(ln.r) and same.theta == pytest.approx(ln.theta)
    # crop -> frame: a crop at origin (50, 30) scaled 2x
    crop_line = line_from_points(np.array([0.0, 0.0]), np.array([10.0, 100.0]))
    fr = line_to_frame(crop_line, (50.0, 30.0), 2.0)
    for p in ((0.0, 0.0), (10.0, 100.0)):
        assert fr.distance(np.array(p) / 2 + [50, 30]) == pytest.approx(0, abs=1e-9)
    seg = clip_line_to_box(ln, (0, 0, 100, 100))
    assert seg is not None and seg[0, 1] >= seg[1, 1]  # lower end first
    assert np.all(seg >= -1e-9) and np.all(seg <= 100 + 1e-9)
    assert clip_line_to_box(Line(500.0, 0.0), (0, 0, 100, 100)) is None
    assert intersect(Line(0.0, 0.0), Line(5.0, 0.0)) is None
    np.testing.assert_allclose(intersect(Line(3.0, 0.0), Line(4.0, math.pi / 2 - 1e-12 - math.pi)), [3, -4], atol=1e-6)


def test_theta_sign_convention_matches_the_documentation() -> None:
    import vision.types as vt

    # top leans right: going up the image (v decreasing) u grows
    leans_right = line_from_points(np.array([100.0, 300.0]), np.array([150.0, 100.0]))
    leans_left = line_from_points(np.array([150.0, 300.0]), np.array([100.0, 100.0]))
    assert leans_right.theta > 0 > leans_left.theta
    assert leans_right.direction[0] > 0 and leans_right.direction[1] < 0  # up the image, to the right
    assert "positive when the top leans right" in " ".join(vt.__doc__.split())
    # a runway ahead: its left sideline leans right, its right sideline leans left
    f = render(Approach(distance_m=600), 640, 360)
    assert f.left.theta > 0 > f.right.theta


def test_refinement_fits_the_sub_pixel_points_when_given() -> None:
    # Two sidelines known to a fraction of a pixel (as edge points carried through a lens's
    # undistortion are); their whole-pixel map loses the fraction. With ``points`` the refined lines
    # follow the exact points; from the map they keep the rounding's error.
    from vision.edges import Crop
    v = np.arange(10.0, 190.0, 0.5)
    truth = {-1: (62.3, -0.1137), 1: (131.6, 0.0931)}  # u at v = 100, du/dv
    us = {k: u0 + g * (v - 100.0) for k, (u0, g) in truth.items()}
    # the whole-pixel map: every point rounded to its pixel
    img = np.zeros((200, 200), np.uint8)
    for u in us.values():
        img[np.rint(v).astype(int), np.rint(u).astype(int)] = 255
    vs_f = np.concatenate([v, v])
    us_f = np.concatenate([us[-1], us[1]])
    crop_poly = np.array([[40, 190], [160, 190], [125, 10], [80, 10]], float)
    crop = Crop(np.zeros((200, 200, 3), np.uint8), (0.0, 0.0), 1.0, crop_poly)
    roi = Roi(crop_poly, (0, 0, 200, 200))
    cfg = LinesConfig(min_votes=40, votes_frac=0.2)
    whole = find_sidelines(img, crop, roi, cfg)
    fine = find_sidelines(img, crop, roi, cfg, points=(vs_f, us_f))

    def err(m) -> float:
        return max(abs(line.u_at(r) - (truth[k][0] + truth[k][1] * (r - 100.0)))
                   for k, line in ((-1, m.left), (1, m.right)) for r in (10.0, 100.0, 190.0))

    assert whole.left is not None and whole.right is not None
    assert err(fine) < 0.005, err(fine)
    assert err(whole) > 3 * err(fine), (err(whole), err(fine))


def test_outermost_rule_groups_sub_pixel_points_by_their_pixel_row() -> None:
    # a painted side stripe: two edges 3 px apart, given as sub-pixel points (undistorted edges) whose
    # rows are not whole numbers; the outermost rule still keeps one point per pixel row, the outer edge
    from vision.edges import Crop
    from vision.lines import refine_line

    v = np.arange(20.0, 180.0) + 0.23
    inner, outer = 100.0 + 0.05 * v, 103.0 + 0.05 * v  # outward: +u
    vs, us = np.concatenate([v, v + 0.1]), np.concatenate([inner, outer])
    crop = Crop(np.zeros((200, 200, 3), np.uint8), (0.0, 0.0), 1.0, np.zeros((4, 2)))
    guess = line_from_points(np.array([101.5 + 0.05 * 20, 20.0]), np.array([101.5 + 0.05 * 180, 180.0]))
    out = +1.0 if guess.normal[0] > 0 else -1.0
    fit = refine_line(np.zeros((200, 200), np.uint8), crop, guess, 4.0, 10, out, (vs, us))
    assert abs(fit.u_at(100.0) - (103.0 + 0.05 * 100.0)) < 0.2, fit.u_at(100.0)
