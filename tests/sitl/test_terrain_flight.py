"""The flight model on the scene's ground: JSBSim's terrain elevation follows the grid under the
aircraft, the clearance over a hill on the approach is reported, and ``expect`` can require it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from sitl.config.scenario import Expect, parse_scenario
from sitl.sim.closed_loop import fly
from sitl.sim.flight import FT, FlightModel
from sitl.sim.ground import TerrainUnderAircraft, counts_for_clearance
from sitl.sim.judge import build_result
from sitl.world.setup import prepare_scenario

LAT0, LON0, ELEV = 47.0, 11.0, 600.0
HILL_M, HILL_E_M, HILL_SIGMA_M = 150.0, -2000.0, 300.0  # a hill on the extended centreline, 2 km out


def _hill_dem(path: Path) -> Path:
    """EPSG:4326: flat at the runway's elevation but for a Gaussian hill under the approach (runway 09)."""
    res, n = 0.0004, 300
    west, north = LON0 - n / 2 * res, LAT0 + n / 2 * res
    lon = west + (np.arange(n) + 0.5) * res
    lat = north - (np.arange(n) + 0.5) * res
    e = (lon[None, :] - LON0) * 111_320.0 * np.cos(np.radians(LAT0))
    nn = (lat[:, None] - LAT0) * 111_132.0
    h = ELEV + HILL_M * np.exp(-0.5 * ((e - HILL_E_M) ** 2 + nn**2) / HILL_SIGMA_M**2)
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1, dtype="float32", crs="EPSG:4326",
                       transform=from_origin(west, north, res, res)) as ds:
        ds.write(h.astype("float32"), 1)
    return path


@pytest.fixture(scope="module")
def prep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hill")
    _hill_dem(folder / "hill.tif")
    sc = parse_scenario({
        "name": "hill", "seed": 1,
        "runway_geometry": {"threshold_lat_deg": LAT0, "threshold_lon_deg": LON0, "elevation_m": ELEV,
                            "heading_deg": 90.0, "length_m": 1500.0},
        "approach": {"glideslope_deg": 6.0, "start_distance_m": 3000.0},
        "scene": {"elevation": "hill.tif", "water": "off", "terrain_radius_m": 5000},
        "expect": {"outcome": "landed", "min_terrain_clearance_m": 30.0},
    }, str(folder / "hill.yaml"))
    return prepare_scenario(sc, folder / "hill.yaml")


def test_jsbsim_terrain_follows_the_grid(prep):
    ground = prep.ground
    assert ground is not None and ground.terrain is not None
    assert ground.elevation_msl_m(HILL_E_M, 0.0) == pytest.approx(ELEV + HILL_M, abs=1.0)  # the hill's top
    fm = FlightModel()
    lat, lon, _ = prep.world.runway_to_geodetic(-2000.0, 0.0, 0.0)  # over the hill top
    fm.initialise_airborne(lat, lon, ELEV + 250.0, ELEV, 90.0, 22.0, -6.0, 0.5, 1)
    hook = TerrainUnderAircraft(prep.world, ground)
    hook(fm)
    fm.step()
    s = fm.state()
    f = fm.fdm
    assert f["position/terrain-elevation-asl-ft"] * FT == pytest.approx(ELEV + HILL_M, abs=1.0)
    # JSBSim's height above ground is over the hill now, not over the runway's elevation.
    assert s.height_agl_m == pytest.approx(s.alt_msl_m - (ELEV + HILL_M) - 0.70, abs=1.0)
    assert s.height_agl_m < 110.0


def test_a_run_over_the_hill_reports_its_clearance(prep):
    flown = fly(prep)
    result = flown.result
    assert result.outcome == "landed"
    t = result.terrain
    assert t is not None and t["elevation"].endswith("hill.tif")
    # On a 6 deg path the aircraft is ~220 m above the threshold 2 km out: about 70 m over the hill top.
    assert 40.0 < t["min_clearance_m"] < 100.0
    assert -2400.0 < t["along_track_m"] < -1600.0  # the lowest point is over the hill
    # The same clearance from the recorded trajectory and the grid, independently of JSBSim's h-agl.
    traj = flown.record.trajectory  # rows in the approach's phases only: the landing ends the run
    ground, world = prep.ground, prep.world
    heights = []
    for lat, lon, alt in zip(traj["lat_deg"], traj["lon_deg"], traj["alt_msl_m"], strict=True):
        e, n, _ = world.enu.to_enu(lat, lon, alt)
        if counts_for_clearance(ground.airfield, float(e), float(n)):
            heights.append(alt - 0.70 - ground.elevation_msl_m(float(e), float(n)))
    assert min(heights) == pytest.approx(t["min_clearance_m"], abs=1.5)  # 10 Hz rows vs 50 Hz ticks
    by_name = {c.name: c for c in result.criteria}
    assert by_name["terrain_clearance"].passed and result.passed
    # Asking for more than the hill leaves fails the run, on the same record.
    strict = replace(prep, scenario=prep.scenario.model_copy(update={"expect": Expect(min_terrain_clearance_m=120)}))
    judged = build_result(strict, flown.record)
    crit = {c.name: c for c in judged.criteria}["terrain_clearance"]
    assert not crit.passed and not judged.passed and crit.actual == t["min_clearance_m"]
