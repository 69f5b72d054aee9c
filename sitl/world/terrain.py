"""The ground under the approach: the scenario's ``scene`` block made into the plain grids scenes/
draws (``scenes.types.TerrainGrid``, ``scenes.types.Orthophoto``) and the flight model flies over.

Where the heights come from, in order:

- ``scene.elevation``: the user's elevation model, a one-band GeoTIFF in any CRS (metres above
  mean sea level), resampled bilinearly onto the grid. Nodata holes and the parts of the grid the
  file does not cover take the nearest valid cell's value (so beyond the file the ground carries
  on at its edge's height). The file must cover the landing threshold.
- ``scene.relief``: without a file, a seeded procedural relief. It is made up, not measured:
  fractal (fBm) noise by spectral synthesis (random phases, amplitude ~ 1/k^1.8 per wavenumber k,
  wavelengths 400 m to 12 km), scaled to 0..``amplitude_m`` above the threshold and faded in over
  the first 2 km off the airfield. Off by default (amplitude 0).
- neither: no grid (flat ground, as before), unless there is sea to draw on flat ground: with
  ``scene.water: on``, or ``auto`` at an airport of the coast table (below).

The grid is square, centred on the threshold, ``scene.terrain_radius_m`` to each side, one spacing
(the file's own resolution, but at most ``MAX_CELLS`` a side and at least ``MIN_SPACING_M``).
Heights are metres above the threshold's elevation (the flat-scene rule of ``sitl/bridges/scenes``:
the Earth's curvature is not subtracted). The airfield (every open runway's pavement plus
``AIRFIELD_MARGIN_M``) is flattened to 0 and blended back to the raw heights over ``BLEND_M`` with
a smoothstep, so the runway data's elevation wins on the airport itself.

Water (``scene.water``): ``auto`` marks the sea on any grid that is built (``sitl.world.water``,
GSHHG full resolution), and builds a flat grid for it at an airport of the runway data that the
coast table (``sitl.world.coast``) lists with the sea within ``scene.terrain_radius_m`` (the table
looks 12 km out: a larger radius does not widen it); ``on`` builds a flat grid for it whenever
there is none, ``off`` never. A runway not from the data (``runway_geometry``, a mission's) is not
looked up: ``auto`` there draws the sea only on a grid built anyway (``on`` asks for it), since
asking the mask costs 9-16 s per process. The airfield itself is never water. Without an
elevation model the sea lies at sea level (-elevation of the threshold), blended up to the
airfield like the rest.

``scene.imagery``: an RGB(A) GeoTIFF in any CRS, resampled to an ENU-aligned image over the
largest ENU rectangle inside the file's footprint (and inside the grid's square), at the file's
resolution up to ``MAX_IMAGE_PX`` a side. Transparent or nodata pixels take their nearest valid
neighbour's colour.

Grounds are cached per process (``ground_for``), keyed by the runway, the files (path, size,
modification time) and the settings: every part of one run gets the same objects, and since the
grids hash by identity the renderer's airport cache keeps working.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scenes.types import Orthophoto, TerrainGrid
from sitl.config.scenario import Scene
from sitl.errors import InputError
from sitl.world import geotiff
from sitl.world import runway_data as data
from sitl.world.model import World, scenario_relative

MAX_CELLS = 801  # grid cells a side (801^2 float32: 2.6 MB)
MIN_SPACING_M = 5.0
RELIEF_SPACING_M = 30.0
AIRFIELD_MARGIN_M = 60.0  # beyond the pavement: the runway strip, held at the runway's elevation
BLEND_M = 400.0  # from the flat airfield to the raw heights
RELIEF_FADE_M = 2000.0  # the procedural relief grows to full over this distance off the airfield
MAX_IMAGE_PX = 4096


@dataclass(frozen=True)
class Rect:
    """A runway's pavement in ENU: centre, unit axis (landing direction), half length and width."""

    centre_e: float
    centre_n: float
    axis_e: float
    axis_n: float
    half_length_m: float
    half_width_m: float


@dataclass(frozen=True, eq=False)
class Ground:
    """What a run's ``scene`` block makes: the grids for scenes/ and the flight model, the airfield
    the terrain is flattened on, and a summary for ``result.json``."""

    terrain: TerrainGrid | None
    imagery: Orthophoto | None
    elevation_m: float  # the threshold's elevation (MSL) the heights are relative to
    airfield: tuple[Rect, ...]
    info: dict[str, Any] = field(default_factory=dict)

    def elevation_msl_m(self, east_m: float, north_m: float) -> float:
        """Ground elevation (m MSL) at an ENU point: the grid's, else the threshold's."""
        if self.terrain is None:
            return self.elevation_m
        return self.elevation_m + height_at_point(self.terrain, east_m, north_m)


def height_at_point(grid: TerrainGrid, east_m: float, north_m: float) -> float:
    """``grid.height_at`` for one point in plain Python (the flight model asks 120 times a second,
    where numpy's per-call overhead would dominate)."""
    h = grid.heights_m
    rows, cols = h.shape
    fx = min(max((east_m - grid.east_min_m) / grid.spacing_m, 0.0), cols - 1.0)
    fy = min(max((north_m - grid.north_min_m) / grid.spacing_m, 0.0), rows - 1.0)
    x0 = min(int(fx), cols - 2)
    y0 = min(int(fy), rows - 2)
    tx, ty = fx - x0, fy - y0
    item = h.item  # a Python float without a numpy scalar in between
    bottom = item(y0, x0) * (1 - tx) + item(y0, x0 + 1) * tx
    top = item(y0 + 1, x0) * (1 - tx) + item(y0 + 1, x0 + 1) * tx
    return bottom * (1 - ty) + top * ty


# The airfield ---------------------------------------------------------------------------------


def airfield_rects(world: World) -> tuple[Rect, ...]:
    """The landing runway's pavement and the airport's other open runways (from the data)."""
    rw = world.runway
    psi = math.radians(rw.heading_deg)
    ax, an = math.sin(psi), math.cos(psi)
    start, end = -rw.displaced_threshold_m, rw.landing_distance_available_m
    mid = (start + end) / 2.0
    rects = [Rect(mid * ax, mid * an, ax, an, (end - start) / 2.0, rw.width_m / 2.0)]
    if rw.source == "ourairports":
        for rec in data.airport_runways(rw.airport):
            if rec.closed:
                continue
            p0 = world.enu.to_enu(rec.low.lat_deg, rec.low.lon_deg, rw.elevation_m)[:2]
            p1 = world.enu.to_enu(rec.high.lat_deg, rec.high.lon_deg, rw.elevation_m)[:2]
            length = float(np.hypot(*(p1 - p0)))
            if length < 1.0:
                continue
            axis = (p1 - p0) / length
            width = rec.width_ft * data.FT if rec.width_ft else rw.width_m
            c = (p0 + p1) / 2.0
            rects.append(Rect(float(c[0]), float(c[1]), float(axis[0]), float(axis[1]), length / 2.0, width / 2.0))
    return tuple(rects)


def airfield_distance_m(rects: tuple[Rect, ...], east_m, north_m):  # noqa: ANN001, ANN201 - float or array
    """Distance (m) from ENU points to the nearest runway pavement (0 on it)."""
    best = None
    for r in rects:
        de, dn = np.asarray(east_m) - r.centre_e, np.asarray(north_m) - r.centre_n
        along = np.abs(de * r.axis_e + dn * r.axis_n) - r.half_length_m
        cross = np.abs(de * r.axis_n - dn * r.axis_e) - r.half_width_m
        d = np.hypot(np.maximum(along, 0.0), np.maximum(cross, 0.0))
        best = d if best is None else np.minimum(best, d)
    return best if np.ndim(best) else float(best)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def airfield_weight(dist_m: np.ndarray, blend_m: float = BLEND_M) -> np.ndarray:
    """0 on the airfield (pavement plus margin), rising smoothly to 1 at ``blend_m`` beyond it."""
    return _smoothstep((dist_m - AIRFIELD_MARGIN_M) / blend_m)


# The procedural relief ------------------------------------------------------------------------


def fractal_relief(rows: int, cols: int, spacing_m: float, seed: int) -> np.ndarray:
    """Seeded fBm noise in 0..1 on a grid: spectral synthesis, amplitude ~ 1/k^1.8 per wavenumber k
    (power ~ 1/k^3.6: a fractional Brownian surface of Hurst exponent 0.8, smooth rolling hills),
    wavelengths 400 m to 12 km."""
    rng = np.random.default_rng(seed)
    n = 1 << max(int(math.ceil(math.log2(max(rows, cols)))), 4)
    ky = np.fft.fftfreq(n, d=spacing_m)[:, None]
    kx = np.fft.rfftfreq(n, d=spacing_m)[None, :]
    k = np.hypot(kx, ky)
    band = (k >= 1.0 / 12000.0) & (k <= 1.0 / 400.0)
    amp = np.where(band, np.power(np.maximum(k, 1e-12), -1.8), 0.0)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=k.shape)
    field_ = np.fft.irfft2(amp * np.exp(1j * phase), s=(n, n))[:rows, :cols]
    lo, hi = float(field_.min()), float(field_.max())
    return (field_ - lo) / (hi - lo) if hi > lo else np.zeros((rows, cols))


# Building ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Key:
    runway: Any  # sitl.world.model.Runway (frozen, hashable)
    elevation: tuple[str, int, int] | None
    imagery: tuple[str, int, int] | None
    relief: tuple[float, int]
    water: str
    radius_m: float
    source: str
    coast_km: float | None = None  # auto at a coastal airport: the coast table's nearest sea (km)


def _file_key(path: Path | None) -> tuple[str, int, int] | None:
    if path is None:
        return None
    try:
        st = path.stat()
        return (str(path.resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        return (str(path), -1, -1)  # missing: the build names it


def ground_for(world: World, scene: Scene | None, source: str | Path | None = None) -> Ground | None:
    """The ground a scenario's ``scene`` block asks for (None: flat ground, nothing to build).
    Paths are resolved like ``scene.assets`` (absolute, else beside the scenario file ``source``)."""
    if scene is None:
        return None
    coast_km = auto_sea_km(world, scene)
    wants_grid = (scene.elevation is not None or scene.relief.amplitude_m > 0 or scene.water == "on"
                  or coast_km is not None)
    if not wants_grid and scene.imagery is None:
        return None
    src = Path(source) if source is not None else Path.cwd() / "<scenario>"
    elevation = scenario_relative(scene.elevation, src) if scene.elevation else None
    imagery = scenario_relative(scene.imagery, src) if scene.imagery else None
    key = _Key(world.runway, _file_key(elevation), _file_key(imagery),
               (float(scene.relief.amplitude_m), int(scene.relief.seed)), scene.water,
               float(scene.terrain_radius_m), str(src), coast_km)
    return _build(key, world)


def auto_sea_km(world: World, scene: Scene) -> float | None:
    """With ``water: auto``, the coast table's nearest sea (km) when it lies within the grid's
    radius of a runway of the data; None otherwise (inland, another setting, or a runway not from
    the data, which is not looked up)."""
    rw = world.runway
    if scene.water != "auto" or rw.source != "ourairports":
        return None
    from sitl.world import coast

    km = coast.nearest_sea_km(rw.airport)
    if km is None or km * 1000.0 > scene.terrain_radius_m:
        return None
    return km


_CACHE: dict[_Key, Ground] = {}
_CACHE_SIZE = 4


def _build(key: _Key, world: World) -> Ground:
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    ground = build_ground(world, key)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = ground
    return ground


def build_ground(world: World, key: _Key) -> Ground:
    rects = airfield_rects(world)
    elev = world.runway.elevation_m
    info: dict[str, Any] = {"water": key.water}
    if key.coast_km is not None:
        info["nearest_sea_km"] = key.coast_km  # from the coast table: why auto built a grid
    terrain = None
    wants_grid = key.elevation is not None or key.relief[0] > 0 or key.water == "on" or key.coast_km is not None
    if wants_grid:
        terrain, grid_info = _terrain(world, key, rects)
        info |= grid_info
    imagery = None
    if key.imagery is not None:
        imagery, image_info = _imagery(world, Path(key.imagery[0]), key.radius_m, rects)
        info["imagery"] = image_info
    return Ground(terrain, imagery, elev, rects, info)


def _grid_axes(radius_m: float, spacing_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    spacing = max(spacing_m, 2.0 * radius_m / (MAX_CELLS - 1), MIN_SPACING_M)
    n = int(math.floor(2.0 * radius_m / spacing)) + 1
    axis = -radius_m + spacing * np.arange(n)
    return axis, axis.copy(), spacing


def _terrain(world: World, key: _Key, rects: tuple[Rect, ...]) -> tuple[TerrainGrid, dict[str, Any]]:
    rw = world.runway
    to_geo = geotiff.EnuToGeodetic(rw.threshold_lat_deg, rw.threshold_lon_deg, rw.elevation_m)
    info: dict[str, Any] = {}
    raster = None
    if key.elevation is not None:
        raster = geotiff.read_raster(Path(key.elevation[0]), "scene.elevation", (1,), "elevation model (1 band, m MSL)")
        spacing = _native_spacing_m(raster, to_geo)
    else:
        spacing = RELIEF_SPACING_M
    east, north, spacing = _grid_axes(key.radius_m, spacing)
    ee, nn = np.meshgrid(east, north)  # row 0: the south edge
    lat, lon = to_geo(ee, nn)
    dist = airfield_distance_m(rects, ee, nn)
    weight = airfield_weight(dist)
    if raster is not None:
        col, row = geotiff.pixel_coords(raster, lat, lon)
        values, valid = geotiff.sample_bilinear(raster, col, row)
        at_threshold = geotiff.sample_bilinear(raster, *geotiff.pixel_coords(raster, np.array(rw.threshold_lat_deg),
                                                                             np.array(rw.threshold_lon_deg)))[1]
        if not bool(at_threshold):
            raise InputError(str(raster.path), "scene.elevation",
                             f"does not cover the landing threshold ({rw.threshold_lat_deg:.5f}, "
                             f"{rw.threshold_lon_deg:.5f}) of {rw.airport} {rw.designator}")
        raw = geotiff.fill_nearest(values[0], valid) - rw.elevation_m
        info["elevation"] = str(raster.path)
        info["filled_cells"] = int((~valid).sum())  # nodata or outside the file: nearest valid value
        sea_level = None
    else:
        amp = key.relief[0]
        raw = amp * fractal_relief(len(north), len(east), spacing, key.relief[1]) if amp > 0 else np.zeros(ee.shape)
        raw = raw * airfield_weight(dist, BLEND_M + RELIEF_FADE_M)
        if amp > 0:
            info["relief"] = {"amplitude_m": amp, "seed": key.relief[1], "kind": "procedural fBm (made up)"}
        sea_level = -rw.elevation_m
    water = None
    if key.water != "off":
        sea = geotiff_sea(lat, lon) & (dist > AIRFIELD_MARGIN_M)
        if sea.any():
            water = sea
            if sea_level is not None:
                raw = np.where(sea, np.minimum(raw, sea_level), raw)
        info["water_fraction"] = round(float(sea.mean()), 4)
    heights = (raw * weight).astype(np.float32)
    grid = TerrainGrid(heights, float(east[0]), float(north[0]), float(spacing), water)
    info |= {"spacing_m": round(float(spacing), 3), "cells": list(heights.shape),
             "extent_enu_m": [float(east[0]), float(north[0]), float(east[-1]), float(north[-1])],
             "height_min_m": round(float(heights.min()), 2), "height_max_m": round(float(heights.max()), 2)}
    return grid, info


def geotiff_sea(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """The sea mask at grid points (a seam for the water dataset)."""
    from sitl.world.water import sea_mask_cached

    return sea_mask_cached(lat, lon)


def _native_spacing_m(raster: geotiff.Raster, to_geo: geotiff.EnuToGeodetic) -> float:
    """The file's pixel size on the ground near the threshold (m): the distance one pixel step
    covers, through the same transforms the sampling uses."""
    lat, lon = to_geo(np.array([0.0, 100.0, 0.0]), np.array([0.0, 0.0, 100.0]))
    col, row = geotiff.pixel_coords(raster, lat, lon)
    per_px_east = math.hypot(col[1] - col[0], row[1] - row[0]) / 100.0  # pixels per metre, east
    per_px_north = math.hypot(col[2] - col[0], row[2] - row[0]) / 100.0
    return 1.0 / max(per_px_east, per_px_north, 1e-9)


def _imagery(world: World, path: Path, radius_m: float, rects: tuple[Rect, ...]) -> tuple[Orthophoto, dict]:
    rw = world.runway
    raster = geotiff.read_raster(path, "scene.imagery", (3, 4), "orthophoto (3 bands RGB or 4 bands RGBA)")
    to_geo = geotiff.EnuToGeodetic(rw.threshold_lat_deg, rw.threshold_lon_deg, rw.elevation_m)
    e0, n0, e1, n1 = _footprint_enu(raster, rw)
    e0, n0, e1, n1 = max(e0, -radius_m), max(n0, -radius_m), min(e1, radius_m), min(n1, radius_m)
    near = max(r.half_length_m + AIRFIELD_MARGIN_M for r in rects) + 1000.0
    if not (e0 < e1 and n0 < n1) or e1 < -near or e0 > near or n1 < -near or n0 > near:
        raise InputError(str(path), "scene.imagery",
                         f"does not overlap the airport ({rw.airport} {rw.designator}, threshold "
                         f"{rw.threshold_lat_deg:.5f}, {rw.threshold_lon_deg:.5f})")
    px = max(_native_spacing_m(raster, to_geo), 0.05)
    px = max(px, (e1 - e0) / MAX_IMAGE_PX, (n1 - n0) / MAX_IMAGE_PX)
    w = max(int(round((e1 - e0) / px)), 2)
    h = max(int(round((n1 - n0) / px)), 2)
    pe, pn = (e1 - e0) / w, (n1 - n0) / h
    east = e0 + pe * (np.arange(w) + 0.5)
    north = n1 - pn * (np.arange(h) + 0.5)  # row 0: the north edge (image order)
    ee, nn = np.meshgrid(east, north)
    lat, lon = to_geo(ee, nn)
    values, valid = geotiff.sample_bilinear(raster, *geotiff.pixel_coords(raster, lat, lon))
    rgb = geotiff.fill_nearest(values, valid)
    rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8).transpose(1, 2, 0)
    photo = Orthophoto(np.ascontiguousarray(rgb), float(e0), float(n0), float(e1), float(n1))
    return photo, {"path": str(path), "pixels": [h, w], "pixel_m": round(float(pe), 4),
                   "extent_enu_m": [round(float(v), 2) for v in (e0, n0, e1, n1)],
                   "filled_pixels": int((~valid).sum())}


def _footprint_enu(raster: geotiff.Raster, rw) -> tuple[float, float, float, float]:  # noqa: ANN001 - a Runway
    """The largest ENU-aligned rectangle inside the file's footprint (its four edges sampled in
    ENU; the inner bounds of a gently rotated quadrilateral)."""
    from pyproj import CRS, Transformer

    from autopilot_stub.geo import EnuFrame

    rows, cols = raster.shape
    a, b, c, d, e, f = raster.transform
    t = np.linspace(0.0, 1.0, 33)
    edges = {
        "west": (np.zeros_like(t), t * rows), "east": (np.full_like(t, cols), t * rows),
        "north": (t * cols, np.zeros_like(t)), "south": (t * cols, np.full_like(t, rows)),
    }
    to_geo = Transformer.from_crs(CRS.from_wkt(raster.crs_wkt), CRS.from_epsg(4326), always_xy=True)
    frame = EnuFrame(rw.threshold_lat_deg, rw.threshold_lon_deg, rw.elevation_m)
    enu = {}
    for name, (cc, rr) in edges.items():
        x, y = a * cc + b * rr + c, d * cc + e * rr + f
        lon, lat = to_geo.transform(x, y)
        enu[name] = np.array([frame.to_enu(la, lo, rw.elevation_m)[:2] for la, lo in zip(lat, lon, strict=True)])
    # Rows run north to south only when the transform's e < 0 (the usual north-up file); use the
    # edges' actual positions rather than their names.
    es = sorted((float(np.mean(v[:, 0])), k) for k, v in enu.items() if k in ("west", "east"))
    ns = sorted((float(np.mean(v[:, 1])), k) for k, v in enu.items() if k in ("north", "south"))
    e_lo, e_hi = enu[es[0][1]][:, 0].max(), enu[es[1][1]][:, 0].min()
    n_lo, n_hi = enu[ns[0][1]][:, 1].max(), enu[ns[1][1]][:, 1].min()
    return float(e_lo), float(n_lo), float(e_hi), float(n_hi)
