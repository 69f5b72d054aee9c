"""The sea from GSHHG's full-resolution shorelines (roaring-landmask, offline): where the runway data
says the coast is, and never under the airport's own ground."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.config.scenario import Scene
from sitl.world import terrain
from sitl.world.model import World, runway_from_ourairports
from sitl.world.water import sea_mask


def _on_centreline(world: World, along_m: float) -> tuple[float, float]:
    lat, lon, _ = world.runway_to_geodetic(along_m, 0.0, 0.0)
    return lat, lon


@pytest.mark.parametrize(("icao", "runway", "sea_before_m", "land_before_m"), [
    ("TNCM", "10", 500.0, 0.0),  # St Maarten: the beach, then the sea under the approach
    ("KSFO", "28R", 500.0, 0.0),  # the bay reaches the threshold (a 1 km grid has farmland there)
    ("EGNS", "26", 1000.0, 0.0),  # Isle of Man: the threshold by the shore
    ("LPMA", "23", 2000.0, 0.0),  # Madeira: the approach over the sea
])
def test_the_sea_is_where_the_coastline_data_puts_it(data_dir, icao, runway, sea_before_m, land_before_m):
    world = World(runway_from_ourairports(icao, runway))
    lat, lon = zip(_on_centreline(world, -sea_before_m), _on_centreline(world, -land_before_m), strict=True)
    sea = sea_mask(np.array(lat), np.array(lon))
    assert sea.tolist() == [True, False]


def test_water_on_the_grid_but_never_on_the_airfield(data_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("RUNWAY_SITL_CACHE", str(tmp_path))
    world = World(runway_from_ourairports("TNCM", "10"))
    g = terrain.ground_for(world, Scene(water="on", terrain_radius_m=2500))
    grid = g.terrain
    assert grid.water is not None and 0.2 < g.info["water_fraction"] < 0.95
    east = grid.east_min_m + grid.spacing_m * np.arange(grid.heights_m.shape[1])
    north = grid.north_min_m + grid.spacing_m * np.arange(grid.heights_m.shape[0])
    ee, nn = np.meshgrid(east, north)
    on_field = terrain.airfield_distance_m(g.airfield, ee, nn) <= terrain.AIRFIELD_MARGIN_M
    assert on_field.any() and not grid.water[on_field].any()
    # Without an elevation model the sea lies at sea level, below the runway (TNCM: 4 m MSL) away from it.
    far_sea = grid.water & (terrain.airfield_distance_m(g.airfield, ee, nn) > 600.0)
    assert far_sea.any()
    assert np.allclose(grid.heights_m[far_sea], -world.runway.elevation_m, atol=0.01)
    assert grid.height_at(0.0, 0.0) == 0.0
    # The grid's answer is kept in the cache folder, and read back the same.
    cached = list((tmp_path / "sea").glob("*.npy"))
    assert len(cached) == 1
    again = terrain.build_ground(world, terrain._Key(world.runway, None, None, (0.0, 0), "on", 2500.0, "x")).terrain
    assert again is not grid and np.array_equal(again.water, grid.water)
    # water: off gives no grid at all for a scene asking for nothing else
    assert terrain.ground_for(world, Scene(water="off")) is None
