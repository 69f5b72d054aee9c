import math

import numpy as np
import pytest

from autopilot_stub.geo import (
    WGS84_A,
    WGS84_B,
    WGS84_E2,
    EnuFrame,
    bearing_deg,
    ecef_to_geodetic,
    geodetic_to_ecef,
    wrap_180,
)


def test_ecef_of_equator_and_pole():
    np.testing.assert_allclose(geodetic_to_ecef(0, 0, 0), [WGS84_A, 0, 0], atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(0, 90, 100), [0, WGS84_A + 100, 0], atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(90, 0, 0), [0, 0, WGS84_B], atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(-90, 0, 0), [0, 0, -WGS84_B], atol=1e-6)


def test_geocentric_radius_matches_independent_formula():
    # Radius of the ellipsoid at geodetic latitude phi, from the closed form
    # r^2 = ((a^2 cos)^2 + (b^2 sin)^2) / ((a cos)^2 + (b sin)^2).
    for lat in (10.0, 35.5, 52.8, 70.0):
        phi = math.radians(lat)
        c, s = math.cos(phi), math.sin(phi)
        num = (WGS84_A**2 * c) ** 2 + (WGS84_B**2 * s) ** 2
        r = math.sqrt(num / ((WGS84_A * c) ** 2 + (WGS84_B * s) ** 2))
        assert np.linalg.norm(geodetic_to_ecef(lat, 23.0, 0.0)) == pytest.approx(r, abs=1e-6)


@pytest.mark.parametrize(
    "lat,lon,alt", [(52.8, -4.13, 6.1), (-33.9, 151.2, 2000.0), (89.5, 10.0, -50.0), (0.0, 180.0, 0.0)]
)
def test_ecef_round_trip(lat, lon, alt):
    la, lo, h = ecef_to_geodetic(geodetic_to_ecef(lat, lon, alt))
    assert la == pytest.approx(lat, abs=1e-11)
    assert (lo - lon + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-11)
    assert h == pytest.approx(alt, abs=1e-6)


def test_enu_north_step_matches_meridian_arc():
    # A small step north along a meridian has length M * dphi, M the meridional radius of curvature.
    lat0 = 52.8
    frame = EnuFrame(lat0, -4.13, 0.0)
    dlat = 0.01
    phi = math.radians(lat0 + dlat / 2)
    m = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * math.sin(phi) ** 2) ** 1.5
    enu = frame.to_enu(lat0 + dlat, -4.13, 0.0)
    assert enu[1] == pytest.approx(m * math.radians(dlat), rel=1e-6)
    assert abs(enu[0]) < 1e-6
    assert enu[2] < 0  # the surface curves away below the tangent plane


def test_enu_round_trip_and_up():
    frame = EnuFrame(47.46, -122.31, 130.0)
    np.testing.assert_allclose(frame.to_enu(47.46, -122.31, 230.0), [0, 0, 100], atol=1e-6)
    for enu in ([1200.0, -3400.0, 250.0], [-25000.0, 18000.0, 3000.0]):
        back = frame.to_enu(*frame.to_geodetic(np.array(enu)))
        np.testing.assert_allclose(back, enu, atol=1e-6)


def test_bearing_and_wrap():
    assert wrap_180(bearing_deg(52.0, -4.0, 52.1, -4.0)) == pytest.approx(0.0, abs=1e-6)
    assert bearing_deg(52.0, -4.0, 52.0, -3.9) == pytest.approx(90.0, abs=0.05)
    assert bearing_deg(52.0, -4.0, 51.9, -4.0) == pytest.approx(180.0, abs=1e-6)
    assert wrap_180(190.0) == pytest.approx(-170.0)
    assert wrap_180(-180.0) == 180.0
