"""Write the made-up Inn valley elevation model the ``lowi-valley`` scenario flies over.

Not a survey: a valley shaped from public figures. Innsbruck (LOWI) lies at 581 m in the Inn
valley, which runs about 255/075 deg true there, about 2 km wide at the floor; the Nordkette to
the north and the Patscherkofel to the south rise to about 2,250-2,300 m, roughly 5 km from the
runway. Here: a floor at the runway's elevation 1.5 km wide (either side of the valley axis through
the threshold), walls rising with a smoothstep to 1,500 m above it at 5 km from the axis, and a
spur 700 m high across the valley 9 km east of the threshold with a 2 km gap in it (the approach
from the east comes through it). In UTM zone 32N (EPSG:32632), 100 m cells, int16 metres, deflate:
well under 200 KB.

    python tools/make_valley_dem.py [OUT.tif]   (default: sitl/resources/terrain/lowi-valley.tif)
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

THRESHOLD_LAT_DEG = 47.2616  # LOWI 26 threshold (OurAirports), rounded
THRESHOLD_LON_DEG = 11.3570
ELEVATION_M = 577.0
VALLEY_AXIS_DEG = 255.0  # true bearing of the valley, down-valley (west-south-west)
FLOOR_HALF_WIDTH_M = 1500.0
RIDGE_M = 1500.0
RIDGE_DISTANCE_M = 5000.0
SPUR_EAST_M = 9000.0
SPUR_HEIGHT_M = 700.0
SPUR_GAP_HALF_M = 1000.0
CELL_M = 100.0
HALF_SIZE_M = 15000.0
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "sitl" / "resources" / "terrain" / "lowi-valley.tif"


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def valley_heights(east_m: np.ndarray, north_m: np.ndarray) -> np.ndarray:
    """Heights (m MSL) of the made-up valley at offsets from the threshold (local metres)."""
    psi = math.radians(VALLEY_AXIS_DEG)
    along = east_m * math.sin(psi) + north_m * math.cos(psi)  # down-valley
    cross = east_m * math.cos(psi) - north_m * math.sin(psi)
    walls = RIDGE_M * _smoothstep((np.abs(cross) - FLOOR_HALF_WIDTH_M) / (RIDGE_DISTANCE_M - FLOOR_HALF_WIDTH_M))
    spur = SPUR_HEIGHT_M * np.exp(-(((-along) - SPUR_EAST_M) / 600.0) ** 2)
    spur *= _smoothstep((np.abs(cross) - SPUR_GAP_HALF_M) / 800.0)
    return ELEVATION_M + np.maximum(walls, spur)


def write(out: Path) -> Path:
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import from_origin

    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    x0, y0 = to_utm.transform(THRESHOLD_LON_DEG, THRESHOLD_LAT_DEG)
    n = int(2 * HALF_SIZE_M / CELL_M)
    west, north = x0 - HALF_SIZE_M, y0 + HALF_SIZE_M
    xs = west + CELL_M * (np.arange(n) + 0.5)
    ys = north - CELL_M * (np.arange(n) + 0.5)
    xx, yy = np.meshgrid(xs, ys)
    # UTM metres as local east/north: within 15 km the grid convergence (~1.7 deg here) turns the
    # valley slightly; the file is made up, and the scenario reads it through its own CRS anyway.
    h = np.rint(valley_heights(xx - x0, yy - y0)).astype(np.int16)
    out.parent.mkdir(parents=True, exist_ok=True)
    with rasterio.open(out, "w", driver="GTiff", width=n, height=n, count=1, dtype="int16", crs="EPSG:32632",
                       transform=from_origin(west, north, CELL_M, CELL_M), nodata=-32768, compress="deflate",
                       predictor=2, tiled=True, blockxsize=256, blockysize=256) as ds:
        ds.write(h, 1)
        ds.update_tags(DESCRIPTION="made-up Inn valley for the lowi-valley scenario (tools/make_valley_dem.py); "
                       "not survey data")
    return out


if __name__ == "__main__":
    path = write(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT)
    print(f"{path} ({path.stat().st_size / 1024:.0f} KB)")
