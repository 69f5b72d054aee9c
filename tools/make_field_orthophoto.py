"""Write a made-up orthophoto of a small field: an RGB GeoTIFF in a projected CRS (UTM), the kind
of survey image a user brings for ``scene.imagery``. Not a real place: mown grass with darker
strips, a 600 m x 20 m asphalt runway with a white centreline and threshold bars, a taxiway and an
apron, and a red marker square 100 m north of the threshold to check the orientation by eye.

    python tools/make_field_orthophoto.py OUT.tif [--lat 47.0 --lon 11.0 --heading 90 --pixel 0.5]

The runway's threshold is at (--lat, --lon), landing on --heading (true); the image covers 1.6 km x
1.0 km around the runway in the UTM zone of the threshold, at --pixel metres (deflate-compressed).
A scenario flies it with ``runway_geometry`` at the same threshold and heading (see docs/g1b.md).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

LENGTH_M, WIDTH_M = 600.0, 20.0


def field_rgb(along: np.ndarray, cross: np.ndarray, north: np.ndarray, east: np.ndarray) -> np.ndarray:
    """(rows, cols, 3) uint8 colours from each pixel's runway-frame (along, cross) and ENU offsets."""
    rng = np.random.default_rng(7)
    grass = np.stack([70 + 0 * along, 110 + 0 * along, 50 + 0 * along], -1)
    stripes = (np.floor(cross / 12.0) % 2 == 0)[..., None]
    rgb = np.where(stripes, grass, grass * 0.85) + rng.normal(0, 6, along.shape + (3,))
    runway = (along >= 0) & (along <= LENGTH_M) & (np.abs(cross) <= WIDTH_M / 2)
    rgb[runway] = (60, 60, 62)
    centreline = (np.abs(cross) <= 0.45) & (np.floor(along / 30.0) % 2 == 0) & (along > 40) & (along < LENGTH_M - 40)
    bars = ((along >= 6) & (along <= 36) & (np.floor((cross + WIDTH_M / 2) / 1.8) % 2 == 0)
            & (np.abs(cross) <= WIDTH_M / 2 - 1.5))
    paint = runway & (centreline | bars)
    rgb[paint] = (235, 235, 235)
    taxiway = (along >= 280) & (along <= 295) & (cross > WIDTH_M / 2) & (cross <= 90)
    apron = (along >= 240) & (along <= 340) & (cross > 90) & (cross <= 150)
    rgb[taxiway | apron] = (95, 95, 98)
    marker = (np.abs(north - 100.0) <= 4) & (np.abs(east) <= 4)
    rgb[marker] = (220, 30, 30)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def write(out: Path, lat: float, lon: float, heading_deg: float, pixel_m: float) -> Path:
    import rasterio
    from pyproj import CRS, Transformer
    from rasterio.transform import from_origin

    zone = int((lon + 180.0) // 6.0) + 1
    crs = CRS.from_epsg((32600 if lat >= 0 else 32700) + zone)
    x0, y0 = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    psi = math.radians(heading_deg)
    mid_e, mid_n = LENGTH_M / 2 * math.sin(psi), LENGTH_M / 2 * math.cos(psi)
    half_w, half_h = 800.0, 500.0
    cols, rows = int(2 * half_w / pixel_m), int(2 * half_h / pixel_m)
    west, north = x0 + mid_e - half_w, y0 + mid_n + half_h
    # UTM metres as local east/north: the few tenths of a degree of grid convergence turn the
    # picture slightly against true north; the scenario reads the file through its CRS, so the
    # truth is the file's georeferencing (the runway drawn here is ~1 m off at its far end).
    east = west + pixel_m * (np.arange(cols) + 0.5) - x0
    nth = north - pixel_m * (np.arange(rows) + 0.5) - y0
    ee, nn = np.meshgrid(east, nth)
    along = ee * math.sin(psi) + nn * math.cos(psi)
    cross = ee * math.cos(psi) - nn * math.sin(psi)
    rgb = field_rgb(along, cross, nn, ee)
    out.parent.mkdir(parents=True, exist_ok=True)
    with rasterio.open(out, "w", driver="GTiff", width=cols, height=rows, count=3, dtype="uint8", crs=crs,
                       transform=from_origin(west, north, pixel_m, pixel_m), compress="deflate", photometric="RGB",
                       tiled=True) as ds:
        ds.write(np.moveaxis(rgb, -1, 0))
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--lat", type=float, default=47.0)
    ap.add_argument("--lon", type=float, default=11.0)
    ap.add_argument("--heading", type=float, default=90.0)
    ap.add_argument("--pixel", type=float, default=0.5)
    a = ap.parse_args()
    path = write(a.out, a.lat, a.lon, a.heading, a.pixel)
    print(f"{path} ({path.stat().st_size / 1e6:.1f} MB)")
