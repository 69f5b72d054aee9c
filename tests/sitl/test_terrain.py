"""The hall's ground: GeoTIFF elevation models and orthophotos (any CRS) resampled into the world's
ENU frame, the airfield flattened, the seeded relief, the sea mask, and the errors users see."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from rasterio.transform import from_origin

from autopilot_stub.geo import EnuFrame
from sitl.bridges import scenes as bridge
from sitl.config.scenario import Relief, Scene, parse_scenario
from sitl.errors import InputError
from sitl.world import terrain
from sitl.world.model import Runway, World

# A made-up runway at 47 N 11 E (UTM zone 32), 600 m MSL, landing 090.
RUNWAY = Runway("TEST", "09", "27", 47.0, 11.0, 600.0, 90.0, 1500.0, 30.0, source="scenario")
LAT_M = 111_132.0  # metres per degree of latitude near 47 N (to 0.1 %)
UTM = "EPSG:32632"


@pytest.fixture(scope="module")
def world() -> World:
    return World(RUNWAY)


def _write(path: Path, bands: np.ndarray, crs: str | None, transform, nodata=None, dtype="float32") -> Path:  # noqa: ANN001
    """A GeoTIFF of ``bands`` (B, rows, cols)."""
    with rasterio.open(path, "w", driver="GTiff", height=bands.shape[1], width=bands.shape[2], count=bands.shape[0],
                       dtype=dtype, crs=crs, transform=transform, nodata=nodata) as ds:
        ds.write(bands.astype(dtype))
    return path


def _slope_4326(path: Path, *, nodata_hole: bool = False) -> Path:
    """EPSG:4326, 0.0005 deg cells: 600 m MSL at the threshold's latitude, +50 m per km north."""
    res, n = 0.0005, 400
    west, north = RUNWAY.threshold_lon_deg - n / 2 * res, RUNWAY.threshold_lat_deg + n / 2 * res
    lat = north - (np.arange(n) + 0.5) * res
    h = np.repeat((600.0 + (lat - RUNWAY.threshold_lat_deg) * LAT_M * 0.05)[:, None], n, 1)
    if nodata_hole:
        h[100:110, 300:310] = -9999.0  # north-east of the airfield
    return _write(path, h[None], "EPSG:4326", from_origin(west, north, res, res), nodata=-9999.0)


def _ridge_utm(path: Path) -> tuple[Path, float]:
    """UTM 32N, 50 m cells: a north-south ridge 400 m high (Gaussian, sigma 500 m) at a fixed
    easting 4 km east of the threshold; the ridge's UTM easting."""
    to_utm = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    x0, y0 = to_utm.transform(RUNWAY.threshold_lon_deg, RUNWAY.threshold_lat_deg)
    ridge_x = x0 + 4000.0
    cell, n = 50.0, 240
    west, north = x0 - 6000.0, y0 + 6000.0
    xs = west + cell * (np.arange(n) + 0.5)
    h = 600.0 + 400.0 * np.exp(-0.5 * ((xs - ridge_x) / 500.0) ** 2)
    return _write(path, np.repeat(h[None, :], n, 0)[None], UTM, from_origin(west, north, cell, cell)), ridge_x


def _ground(world: World, **scene) -> terrain.Ground:  # noqa: ANN003
    g = terrain.ground_for(world, Scene(**({"water": "off"} | scene)))
    assert g is not None
    return g


def test_no_scene_settings_build_nothing(world):
    assert terrain.ground_for(world, Scene()) is None  # flat ground, as before: nothing for the renderer
    assert bridge.airport_for(world, 0, scene=Scene()).terrain is None


def test_slope_in_wgs84_lands_at_the_right_enu_heights(world, tmp_path):
    g = _ground(world, elevation=str(_slope_4326(tmp_path / "slope.tif")), terrain_radius_m=4000)
    grid = g.terrain
    assert grid.spacing_m == pytest.approx(0.0005 * LAT_M * math.cos(math.radians(47)), rel=0.01)  # the file's
    for east, north in [(0.0, 2500.0), (-1500.0, -3000.0), (3000.0, 1800.0)]:
        assert grid.height_at(east, north) == pytest.approx(0.05 * north, abs=1.0), (east, north)
    # The airfield is flat at the threshold's elevation, whatever the file says there...
    for along in (-50.0, 0.0, 750.0, 1500.0, 1550.0):
        assert grid.height_at(along, 0.0) == pytest.approx(0.0, abs=1e-3)
    # (to the margin less one cell: between grid nodes the height is interpolated)
    assert grid.height_at(750.0, 15.0 + terrain.AIRFIELD_MARGIN_M - grid.spacing_m) == pytest.approx(0.0, abs=1e-3)
    # ...and blends back to the file's heights: partway at half the blend, all the way past it.
    mid = 15.0 + terrain.AIRFIELD_MARGIN_M + terrain.BLEND_M / 2
    assert 0.2 * 0.05 * mid < grid.height_at(750.0, mid) < 0.8 * 0.05 * mid
    far = 15.0 + terrain.AIRFIELD_MARGIN_M + terrain.BLEND_M + 10.0
    assert grid.height_at(750.0, far) == pytest.approx(0.05 * far, abs=1.0)
    assert g.info["elevation"].endswith("slope.tif")


def test_ridge_in_utm_stands_where_its_easting_is(world, tmp_path):
    path, ridge_x = _ridge_utm(tmp_path / "ridge.tif")
    g = _ground(world, elevation=str(path), terrain_radius_m=5000)
    to_geo = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    frame = EnuFrame(RUNWAY.threshold_lat_deg, RUNWAY.threshold_lon_deg, RUNWAY.elevation_m)
    to_utm = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    _, y0 = to_utm.transform(RUNWAY.threshold_lon_deg, RUNWAY.threshold_lat_deg)
    crest_e = []
    for dy in (-3000.0, 0.0, 2500.0):
        lon, lat = to_geo.transform(ridge_x, y0 + dy)  # the crest, in the file's own CRS
        e, n, _ = frame.to_enu(lat, lon, RUNWAY.elevation_m)
        crest_e.append(e)
        assert g.terrain.height_at(e, n) == pytest.approx(400.0, abs=1.0)
        lon, lat = to_geo.transform(ridge_x + 500.0, y0 + dy)  # one sigma east of it
        e, n, _ = frame.to_enu(lat, lon, RUNWAY.elevation_m)
        assert g.terrain.height_at(e, n) == pytest.approx(400.0 * math.exp(-0.5), abs=1.0)
    # The grid is ENU, not UTM: 2 deg east of zone 32's central meridian the UTM grid turns about
    # 1.5 deg from true north, so the crest (a UTM easting) runs askew in ENU by ~140 m over 5.5 km.
    assert 100.0 < abs(crest_e[0] - crest_e[2]) < 180.0


def test_nodata_and_the_part_beyond_the_file_are_filled(world, tmp_path):
    g = _ground(world, elevation=str(_slope_4326(tmp_path / "hole.tif", nodata_hole=True)), terrain_radius_m=12000)
    grid = g.terrain
    assert np.all(np.isfinite(grid.heights_m))
    assert g.info["filled_cells"] > 0
    # The hole (about 4.4 km north, 3.8 km east) takes its neighbours' heights: the slope carries on.
    assert grid.height_at(3900.0, 4500.0) == pytest.approx(0.05 * 4500.0, abs=15.0)
    # Beyond the file's north edge (0.1 deg: 11.1 km) the height stays at the edge row's value.
    edge = 0.05 * (0.1 - 0.00025) * LAT_M
    assert grid.height_at(0.0, 11500.0) == pytest.approx(edge, abs=1.0)
    assert grid.height_at(0.0, 11900.0) == pytest.approx(edge, abs=1.0)


def test_orthophoto_marks_land_where_and_how_they_should(world, tmp_path):
    # A grey UTM image, 2 m pixels, with a red block 300 m east and a green block 400 m north of
    # the threshold: both must land at those ENU places, north up, in the resampled image.
    to_utm = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    x0, y0 = to_utm.transform(RUNWAY.threshold_lon_deg, RUNWAY.threshold_lat_deg)
    px, n = 2.0, 600
    west, north = x0 - 600.0, y0 + 600.0
    rgb = np.full((3, n, n), 100, np.uint8)

    def block(x: float, y: float, colour: tuple[int, int, int]) -> None:
        c, r = int((x - west) / px), int((north - y) / px)
        rgb[:, r - 3:r + 4, c - 3:c + 4] = np.array(colour, np.uint8)[:, None, None]

    block(x0 + 300.0, y0, (255, 0, 0))
    block(x0, y0 + 400.0, (0, 255, 0))
    path = _write(tmp_path / "photo.tif", rgb, UTM, from_origin(west, north, px, px), dtype="uint8")
    photo = _ground(world, imagery=str(path)).imagery
    assert photo.rgb.dtype == np.uint8 and photo.rgb.shape[2] == 3
    h, w = photo.rgb.shape[:2]
    pe = (photo.east_max_m - photo.east_min_m) / w
    pn = (photo.north_max_m - photo.north_min_m) / h
    assert pe == pytest.approx(2.0, rel=0.05)

    def centre(mask: np.ndarray) -> tuple[float, float]:
        rows, cols = np.nonzero(mask)
        return photo.east_min_m + (cols.mean() + 0.5) * pe, photo.north_max_m - (rows.mean() + 0.5) * pn

    red = (photo.rgb[..., 0] > 200) & (photo.rgb[..., 1] < 60)
    green = (photo.rgb[..., 1] > 200) & (photo.rgb[..., 0] < 60)
    frame = EnuFrame(RUNWAY.threshold_lat_deg, RUNWAY.threshold_lon_deg, RUNWAY.elevation_m)
    to_geo = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    for mask, (x, y) in ((red, (x0 + 300.0, y0)), (green, (x0, y0 + 400.0))):
        lon, lat = to_geo.transform(x, y)
        want = frame.to_enu(lat, lon, RUNWAY.elevation_m)[:2]
        assert np.hypot(*(np.array(centre(mask)) - want)) < 3.0  # within 1.5 pixels
    # north up: the green block (north) is in the upper half of the image
    assert np.nonzero(green)[0].mean() < h / 2
    # the airport's Airport gets the same object (one per run)
    airport = bridge.airport_for(world, 0, scene=Scene(imagery=str(path), water="off"))
    assert airport.imagery is photo
    # the photo shows its own runways; the rig's are drawn over it only when the scenario asks
    assert airport.imagery_runways
    drawn = bridge.airport_for(world, 0, scene=Scene(imagery=str(path), water="off", runways_over_imagery=True))
    assert not drawn.imagery_runways and drawn.imagery is photo
    assert not bridge.airport_for(world, 0, scene=Scene(water="off")).imagery_runways  # no photo: runways drawn


def test_the_ground_is_built_once_per_run(world, tmp_path):
    path = _slope_4326(tmp_path / "once.tif")
    scene = Scene(elevation=str(path), water="off", terrain_radius_m=3000)
    a = bridge.airport_for(world, 0, scene=scene)
    b = bridge.airport_for(world, 0, scene=scene)
    assert a.terrain is b.terrain and a.terrain is not None


def test_relief_is_seeded_flat_on_the_airfield_and_bounded(world):
    a = _ground(world, relief=Relief(amplitude_m=300.0, seed=4), terrain_radius_m=6000).terrain
    b = terrain.build_ground(world, terrain._Key(RUNWAY, None, None, (300.0, 4), "off", 6000.0, "x")).terrain
    c = _ground(world, relief=Relief(amplitude_m=300.0, seed=5), terrain_radius_m=6000).terrain
    assert np.array_equal(a.heights_m, b.heights_m)  # the same seed: the same bytes
    assert not np.array_equal(a.heights_m, c.heights_m)
    assert 0.0 <= float(a.heights_m.min()) and float(a.heights_m.max()) <= 300.0 + 1e-3
    assert float(a.heights_m.max()) > 100.0  # it is there, away from the airport
    assert a.height_at(750.0, 0.0) == 0.0 and a.height_at(-50.0, 20.0) == pytest.approx(0.0, abs=1e-3)


def test_scene_fields_validate():
    sc = parse_scenario({"airport": "EGFD", "runway": "17",
                         "scene": {"elevation": "dem.tif", "water": "off", "terrain_radius_m": 5000}})
    assert sc.scene.elevation == "dem.tif" and sc.scene.relief.amplitude_m == 0.0
    with pytest.raises(InputError, match="scene.water"):
        parse_scenario({"airport": "EGFD", "runway": "17", "scene": {"water": "sometimes"}})
    with pytest.raises(InputError, match="not both"):
        parse_scenario({"airport": "EGFD", "runway": "17",
                        "scene": {"elevation": "dem.tif", "relief": {"amplitude_m": 100}}})
    with pytest.raises(InputError, match="expect.min_terrain_clearance_m"):
        parse_scenario({"airport": "EGFD", "runway": "17", "expect": {"min_terrain_clearance_m": -5}})


def _error(world: World, **scene) -> InputError:  # noqa: ANN003
    with pytest.raises(InputError) as info:
        terrain.ground_for(world, Scene(**({"water": "off"} | scene)))
    return info.value


def test_bad_files_are_input_errors_naming_file_and_field(world, tmp_path):
    missing = _error(world, elevation=str(tmp_path / "nope.tif"))
    assert missing.field == "scene.elevation" and "nope.tif" in missing.source and "no such file" in missing.message
    text = tmp_path / "notes.tif"
    text.write_text("not a raster\n")
    assert "GeoTIFF" in _error(world, elevation=str(text)).message
    png = tmp_path / "image.png"
    _write_png(png)
    assert "expected a GeoTIFF" in _error(world, imagery=str(png)).message
    no_crs = _write(tmp_path / "nocrs.tif", np.zeros((1, 8, 8)), None, from_origin(11.0, 47.0, 0.001, 0.001))
    err = _error(world, elevation=str(no_crs))
    assert "coordinate reference system" in err.message and err.source.endswith("nocrs.tif")
    far = _write(tmp_path / "far.tif", np.zeros((1, 8, 8)), "EPSG:4326", from_origin(20.0, 40.0, 0.001, 0.001))
    assert "does not cover the landing threshold" in _error(world, elevation=str(far)).message
    far_photo = _write(tmp_path / "farphoto.tif", np.zeros((3, 8, 8)), "EPSG:4326",
                       from_origin(11.2, 47.2, 0.001, 0.001), dtype="uint8")
    err = _error(world, imagery=str(far_photo))
    assert err.field == "scene.imagery" and "does not overlap the airport" in err.message
    two = _write(tmp_path / "two.tif", np.zeros((2, 8, 8)), "EPSG:4326", from_origin(10.99, 47.01, 0.005, 0.005))
    assert "2 band(s), expected 1" in _error(world, elevation=str(two)).message
    one = _write(tmp_path / "one.tif", np.zeros((1, 8, 8)), "EPSG:4326", from_origin(10.99, 47.01, 0.005, 0.005),
                 dtype="uint8")
    assert "1 band(s), expected 3 or 4" in _error(world, imagery=str(one)).message


def _write_png(path: Path) -> None:
    import cv2

    cv2.imwrite(str(path), np.zeros((8, 8, 3), np.uint8))


def test_scenario_paths_resolve_beside_the_scenario_file(world, tmp_path):
    (tmp_path / "maps").mkdir()
    _slope_4326(tmp_path / "maps" / "dem.tif")
    g = terrain.ground_for(world, Scene(elevation="maps/dem.tif", water="off", terrain_radius_m=2000),
                           source=tmp_path / "s.yaml")
    assert g is not None and g.info["elevation"] == str((tmp_path / "maps" / "dem.tif").resolve())
