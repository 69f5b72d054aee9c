import math

import pytest

from autopilot_stub import guidance as gd


def test_l1_turns_towards_the_line():
    p = gd.L1Params()
    # Track runs north along x = 0. Left of it (west), flying north: steer right (+).
    acc, cross = gd.l1_line((-50.0, 0.0), (0.0, 25.0), (0.0, -1000.0), (0.0, 1000.0), p)
    assert acc > 0 and cross == pytest.approx(-50.0)
    acc, cross = gd.l1_line((50.0, 0.0), (0.0, 25.0), (0.0, -1000.0), (0.0, 1000.0), p)
    assert acc < 0 and cross == pytest.approx(50.0)
    acc, _ = gd.l1_line((0.0, 0.0), (0.0, 25.0), (0.0, -1000.0), (0.0, 1000.0), p)
    assert acc == pytest.approx(0.0, abs=1e-9)


def test_l1_loiter_pulls_inwards_and_circles():
    p = gd.L1Params()
    # On a clockwise circle of 100 m at its north point, flying east: a right turn of v^2/r.
    acc, err = gd.l1_loiter((0.0, 100.0), (20.0, 0.0), (0.0, 0.0), 100.0, True, p)
    assert err == pytest.approx(0.0) and acc == pytest.approx(20.0**2 / 100.0, rel=0.05)
    acc_out, err_out = gd.l1_loiter((0.0, 160.0), (20.0, 0.0), (0.0, 0.0), 100.0, True, p)
    assert err_out > 0 and acc_out > acc


def test_glide_path_and_deviation():
    g = gd.GlidePath(0.0, 0.0, 10.0, 0.0, math.radians(6.0))  # landing north onto (0, 0)
    assert g.distance_to_aim_m(0.0, -1000.0) == pytest.approx(1000.0)
    assert g.target_alt_msl_m(0.0, -1000.0) == pytest.approx(10.0 + 1000 * math.tan(math.radians(6.0)))
    assert g.deviation_deg(0.0, -1000.0, g.target_alt_msl_m(0.0, -1000.0)) == pytest.approx(0.0, abs=1e-9)
    assert g.deviation_deg(0.0, -1000.0, 200.0) > 0


def test_flare_law_is_continuous_and_reaches_the_ground():
    tau, td = 2.0, 0.4
    assert gd.flare_sink_target(8.0, tau, td) == pytest.approx(4.4)
    assert gd.flare_sink_target(0.0, tau, td) == pytest.approx(td)
    assert gd.auto_flare_height_m(1.0, 2.0) == 3.0  # never below 3 m
    assert gd.auto_flare_height_m(3.8, 2.0) == pytest.approx(7.6)
