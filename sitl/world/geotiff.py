"""Reading a user's GeoTIFF (an elevation model or an orthophoto, in any CRS) and sampling it at
points of the world's ENU frame.

The sampling goes ENU -> WGS84 (ECEF through pyproj, exact) -> the file's CRS (pyproj) -> the
file's pixel grid (its affine transform) -> bilinear interpolation of the pixel centres. Nodata
(the file's nodata value, NaN, or a zero alpha band) never enters an interpolated value: the
bilinear weights of the valid neighbours are renormalised, and a point with no valid neighbour is
reported invalid, for the caller to fill.

Every problem with a file is an ``InputError`` naming the file and the scenario field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot_stub.geo import enu_rotation, geodetic_to_ecef
from sitl.errors import InputError


@dataclass(frozen=True)
class Raster:
    """One GeoTIFF read into memory: ``bands`` (B, rows, cols) float64 with ``valid`` (rows, cols)."""

    path: Path
    field: str  # the scenario field that named it, for errors
    bands: np.ndarray
    valid: np.ndarray
    crs_wkt: str
    transform: tuple[float, float, float, float, float, float]  # affine a, b, c, d, e, f (x = a*col + b*row + c)

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.bands.shape[1]), int(self.bands.shape[2])


def read_raster(path: Path, field: str, bands: tuple[int, ...], what: str) -> Raster:
    """Read a GeoTIFF whose band count is one of ``bands``; ``what`` names the content in errors."""
    import rasterio
    from rasterio.errors import RasterioIOError

    src = str(path)
    if not path.is_file():
        raise InputError(src, field, f"no such file (expected a GeoTIFF {what})")
    try:
        ds = rasterio.open(path)
    except RasterioIOError as exc:
        raise InputError(src, field, f"not a readable GeoTIFF ({_first_line(exc)}); expected a GeoTIFF "
                                     f"{what}") from None
    with ds:
        if ds.driver != "GTiff":
            raise InputError(src, field, f"is a {ds.driver} raster, expected a GeoTIFF {what}")
        if ds.crs is None:
            raise InputError(src, field, "has no coordinate reference system (CRS); write one into the GeoTIFF "
                                         "(e.g. gdal_edit.py -a_srs EPSG:32632 FILE)")
        if ds.count not in bands:
            want = " or ".join(str(b) for b in bands)
            raise InputError(src, field, f"has {ds.count} band(s), expected {want} for {what}")
        t = ds.transform
        if t.is_identity:
            raise InputError(src, field, "has no georeferencing (identity transform)")
        data = ds.read(masked=True).astype(np.float64)  # the nodata value and internal masks -> masked
        valid = ~np.ma.getmaskarray(data).any(axis=0)
        values = np.ma.getdata(data)
        valid &= np.all(np.isfinite(values), axis=0)
        if ds.count == 4:  # RGBA: a transparent pixel is no data
            valid &= values[3] > 0
            values = values[:3]
        if not valid.any():
            raise InputError(src, field, "holds no valid pixel (everything is nodata)")
        return Raster(path, field, values, valid, ds.crs.to_wkt(), (t.a, t.b, t.c, t.d, t.e, t.f))


def _first_line(exc: Exception) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


class EnuToGeodetic:
    """Vectorised ENU (of a geodetic origin) -> WGS84 latitude/longitude, through ECEF."""

    def __init__(self, lat0_deg: float, lon0_deg: float, alt0_m: float) -> None:
        from pyproj import Transformer

        self._origin = geodetic_to_ecef(lat0_deg, lon0_deg, alt0_m)
        self._rot = enu_rotation(lat0_deg, lon0_deg)
        self._to_geo = Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)

    def __call__(self, east_m: np.ndarray, north_m: np.ndarray, up_m: np.ndarray | float = 0.0) -> tuple[
            np.ndarray, np.ndarray]:
        """(lat_deg, lon_deg) of ENU points (any matching shapes)."""
        e, n = np.broadcast_arrays(np.asarray(east_m, float), np.asarray(north_m, float))
        u = np.broadcast_to(np.asarray(up_m, float), e.shape)
        enu = np.stack([e.ravel(), n.ravel(), u.ravel()])
        ecef = self._origin[:, None] + self._rot.T @ enu
        lon, lat, _ = self._to_geo.transform(ecef[0], ecef[1], ecef[2])
        return np.asarray(lat).reshape(e.shape), np.asarray(lon).reshape(e.shape)


def pixel_coords(raster: Raster, lat_deg: np.ndarray, lon_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fractional (col, row) in ``raster`` of WGS84 points, in pixel-centre coordinates (0 = the
    first pixel's centre)."""
    from pyproj import CRS, Transformer

    to_file = Transformer.from_crs(CRS.from_epsg(4326), CRS.from_wkt(raster.crs_wkt), always_xy=True)
    x, y = to_file.transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
    x, y = np.asarray(x, float), np.asarray(y, float)
    a, b, c, d, e, f = raster.transform
    det = a * e - b * d
    dx, dy = x - c, y - f
    col = (e * dx - b * dy) / det - 0.5
    row = (-d * dx + a * dy) / det - 0.5
    return col, row


def sample_bilinear(raster: Raster, col: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear values (B, ...) at fractional pixel-centre coordinates, and where they are valid.

    Outside the raster (beyond half a pixel of the edge centres) a point is invalid; at the rim
    it takes the edge pixel's value. Invalid neighbours are left out and the weights renormalised."""
    rows, cols = raster.shape
    inside = (col >= -0.5) & (col <= cols - 0.5) & (row >= -0.5) & (row <= rows - 0.5)
    cc = np.clip(col, 0.0, cols - 1.0)
    rr = np.clip(row, 0.0, rows - 1.0)
    c0 = np.clip(np.floor(cc).astype(np.int64), 0, max(cols - 2, 0))
    r0 = np.clip(np.floor(rr).astype(np.int64), 0, max(rows - 2, 0))
    c1 = np.minimum(c0 + 1, cols - 1)
    r1 = np.minimum(r0 + 1, rows - 1)
    tx, ty = cc - c0, rr - r0
    total = np.zeros((raster.bands.shape[0], *np.shape(col)))
    weight = np.zeros(np.shape(col))
    for ri, ci, w in ((r0, c0, (1 - tx) * (1 - ty)), (r0, c1, tx * (1 - ty)),
                      (r1, c0, (1 - tx) * ty), (r1, c1, tx * ty)):
        ok = raster.valid[ri, ci]
        w = np.where(ok, w, 0.0)
        total += raster.bands[:, ri, ci] * w
        weight += w
    good = inside & (weight > 1e-9)
    out = np.where(good, total / np.where(weight > 1e-9, weight, 1.0), 0.0)
    return out, good


def fill_nearest(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``values`` (..., rows, cols) with each invalid cell set to its nearest valid cell's value
    (the nodata holes and the parts of the grid the file does not cover take the edge value)."""
    from scipy import ndimage

    if valid.all():
        return values
    _, (ri, ci) = ndimage.distance_transform_edt(~valid, return_indices=True)
    return values[..., ri, ci]
