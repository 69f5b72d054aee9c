import math

import numpy as np
import pytest

from sitl.errors import InputError
from sitl.world import runway_data as data
from sitl.world.model import World, runway_from_approach, runway_from_ourairports


def test_egfd_17_from_ourairports(data_dir):
    rw = runway_from_ourairports("EGFD", "17")
    assert rw.designator == "17" and rw.opposite_designator == "35"
    assert rw.width_m == pytest.approx(151 * 0.3048)
    assert rw.length_m == pytest.approx(7500 * 0.3048)
    assert rw.displaced_threshold_m == pytest.approx(311 * 0.3048)
    assert rw.elevation_m == pytest.approx(20 * 0.3048)
    # OurAirports lists 169.7 deg true; ours comes from the two ends' coordinates.
    assert rw.heading_deg == pytest.approx(169.7, abs=0.5)
    # The threshold is displaced 311 ft down the runway from the physical end.
    world = World(rw)
    end = world.geodetic_to_runway(52.81529998779297, -4.130280017852783, rw.elevation_m)
    assert end[0] == pytest.approx(-rw.displaced_threshold_m, abs=0.05)
    assert end[1] == pytest.approx(0.0, abs=0.05)


def test_runway_length_agrees_with_end_coordinates(data_dir):
    # The distance between the listed ends should match the listed length (data sanity + geodesy).
    for icao, rwy in [("KSEA", "16L"), ("EGNS", "08"), ("KBFI", "14R")]:
        rw = runway_from_ourairports(icao, rwy)
        world = World(rw)
        wanted = data.normalise_designator(rwy)
        rec = next(r for r in data.airport_runways(icao) if wanted in (r.low.ident, r.high.ident))
        far = rec.high if rec.low.ident == rw.designator else rec.low
        along = world.geodetic_to_runway(far.lat_deg, far.lon_deg, rw.elevation_m)[0]
        assert along + rw.displaced_threshold_m == pytest.approx(rw.length_m, rel=0.02), icao


def test_designator_normalisation(data_dir):
    assert runway_from_ourairports("egns", "8").designator == "08"
    assert data.normalise_designator("9l") == "09L"


def test_unknown_airport_and_runway_errors(data_dir):
    with pytest.raises(InputError, match="unknown airport 'QQQQ'"):
        runway_from_ourairports("QQQQ", "09")
    with pytest.raises(InputError, match=r"runway '18' not found at EGFD; available: 05, 15, 17, 23, 33, 35"):
        runway_from_ourairports("EGFD", "18")


def test_missing_data_dir_is_a_clear_error(tmp_path, monkeypatch):
    data.set_data_dir(tmp_path)
    try:
        with pytest.raises(InputError, match="ourairports-runways.csv"):
            data.data_dir()
    finally:
        data.set_data_dir(None)


def test_runway_frame_round_trip(data_dir):
    world = World(runway_from_ourairports("KSEA", "16L"))
    pts = np.array([[0.0, 0.0, 0.0], [-3000.0, 12.5, 157.0], [800.0, -20.0, 3.0]])
    np.testing.assert_allclose(world.enu_to_runway(world.runway_to_enu(pts)), pts, atol=1e-9)
    lat, lon, alt = world.runway_to_geodetic(1000.0, 5.0, 50.0)
    np.testing.assert_allclose(world.geodetic_to_runway(lat, lon, alt), [1000.0, 5.0, 50.0], atol=1e-6)
    # Cross-track is positive to the right: for a runway heading ~180, right is west.
    enu = world.runway_to_enu(np.array([0.0, 10.0, 0.0]))
    assert enu[0] < -9.9


def test_runway_from_approach():
    frame_lat, frame_lon = 50.0, 8.0
    prev = (frame_lat - 0.03, frame_lon)  # 3.3 km south: landing north
    rw = runway_from_approach(frame_lat, frame_lon, 120.0, *prev, aim_point_m=100.0)
    assert rw.heading_deg == pytest.approx(0.0, abs=1e-6) or rw.heading_deg == pytest.approx(360.0, abs=1e-6)
    assert rw.designator == "36" and rw.opposite_designator == "18"
    world = World(rw)
    aim = world.geodetic_to_runway(frame_lat, frame_lon, 120.0)
    assert aim[0] == pytest.approx(100.0, abs=0.01) and abs(aim[1]) < 0.01
    assert math.isclose(rw.elevation_m, 120.0)
