"""Stills of the terrain, water and orthophoto drape (docs/images/g1a/), drawn with the Renderer.

Run: ``PYTHONPATH=. python tools/render_terrain_stills.py [out_dir]``. The ground is made here
(no files): a valley with 1,500 m ridges 5 km either side of the runway, an island runway in a
sea, and a made-up field's orthophoto with a red square at a known place.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

from scenes.geometry import approach_pose
from scenes.renderer import Renderer
from scenes.types import Airport, CameraIntrinsics, Orthophoto, RunwayGeometry, TerrainGrid, Weather


def _smoothstep(a: float, b: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _noise(shape: tuple[int, int], seed: int, octaves: int = 5) -> np.ndarray:
    """Sum of upsampled random grids: a cheap fractal relief in 0..1."""
    rng = np.random.default_rng(seed)
    out = np.zeros(shape)
    for o in range(octaves):
        n = 4 * 2**o
        g = rng.random((n + 1, n + 1))
        yi = np.linspace(0, n, shape[0])
        xi = np.linspace(0, n, shape[1])
        rows = np.array([np.interp(xi, np.arange(n + 1), r) for r in g])
        out += np.array([np.interp(yi, np.arange(n + 1), c) for c in rows.T]).T / 2**o
    return (out - out.min()) / (out.max() - out.min())


def valley(rwy: RunwayGeometry) -> TerrainGrid:
    """A valley along the runway axis at the runway's level, ridges 1,500 m high 5 km to each side."""
    s, half = 60.0, 24_000.0
    e = np.arange(-half, half + s, s)
    ee, nn = np.meshgrid(e, e)
    across = ee * rwy.right_enu[0] + nn * rwy.right_enu[1]
    along = ee * rwy.axis_enu[0] + nn * rwy.axis_enu[1]
    rough = _noise(ee.shape, 3)
    wall = _smoothstep(1800.0, 5000.0, np.abs(across + 400 * np.sin(along / 3000.0)))
    h = wall * (1200.0 + 600.0 * rough) + 80.0 * rough * _smoothstep(1200, 2500, np.abs(across))
    flat = _smoothstep(600.0, 1500.0, np.abs(across)) + _smoothstep(rwy.length_m + 800, rwy.length_m + 2500, along)
    h *= np.clip(flat + _smoothstep(-800, -2500, along), 0, 1)
    return TerrainGrid(h.astype(np.float32), -half, -half, s)


def island(rwy: RunwayGeometry) -> TerrainGrid:
    """An island 2.5 km round the runway with a hill to one side; the sea 3 m below the runway."""
    s, half = 40.0, 12_000.0
    e = np.arange(-half, half + s, s)
    ee, nn = np.meshgrid(e, e)
    c = rwy.to_enu(np.array(rwy.length_m / 2), np.array(0.0))
    r = np.hypot(ee - c[0], nn - c[1]) * (1 + 0.25 * (_noise(ee.shape, 7, 4) - 0.5))
    land = r < 2600.0
    hill = 260.0 * np.exp(-(((ee - c[0] - 1500) ** 2 + (nn - c[1] + 900) ** 2) / 900.0**2))
    h = np.where(land, np.maximum(hill, 0.0) + 4.0 * _smoothstep(2000, 2600, r) * 0, -3.0)
    return TerrainGrid(h.astype(np.float32), -half, -half, s, water=~land)


def field_photo(rwy: RunwayGeometry) -> Orthophoto:
    """A made-up 3 × 3 km field photo: fields, a hedge grid, the runway, a red square at (-300, -160) m."""
    res, e0, n0, size = 2.0, -1500.0, -1500.0, 3000.0
    n = int(size / res)
    x = e0 + (np.arange(n) + 0.5) * res
    y = n0 + size - (np.arange(n) + 0.5) * res  # row 0 north
    xx, yy = np.meshgrid(x, y)
    cells = (np.floor(xx / 250) + 3 * np.floor(yy / 180)).astype(int) % 5
    palette = np.array([[96, 120, 60], [130, 140, 70], [150, 130, 90], [80, 105, 50], [170, 160, 110]])
    img = palette[cells].astype(np.float64) * (0.9 + 0.2 * _noise(xx.shape, 11, 6))[..., None]
    hedge = (np.abs(((xx + 125) % 250) - 125) < 3) | (np.abs(((yy + 90) % 180) - 90) < 3)
    img[hedge] = (40, 60, 30)
    along = xx * rwy.axis_enu[0] + yy * rwy.axis_enu[1]
    across = xx * rwy.right_enu[0] + yy * rwy.right_enu[1]
    on = (np.abs(across) < rwy.width_m / 2) & (along > -rwy.displaced_threshold_m) & (along < rwy.length_m)
    img[on] = (70, 70, 72)
    img[(np.abs(across) < 1) & on & ((along // 30) % 2 == 0)] = (230, 230, 230)
    img[(np.abs(xx + 300) < 40) & (np.abs(yy + 160) < 40)] = (220, 20, 20)
    return Orthophoto(np.clip(img, 0, 255).astype(np.uint8), e0, n0, e0 + size, n0 + size)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    intr = CameraIntrinsics.from_fov(1280, 720, 60.0)
    innsbruck = RunwayGeometry("26", "08", 45.0, 2000.0, 0.0, heading_deg=261.0)
    madeira = RunwayGeometry("23", "05", 45.0, 2781.0, 0.0, heading_deg=230.0)
    field = RunwayGeometry("27", "09", 23.0, 800.0, 0.0, heading_deg=270.0)
    shots = (
        ("valley_approach", Airport("LOWI", innsbruck, seed=2, terrain=valley(innsbruck)),
         approach_pose(innsbruck, 6000.0, 3.0, pitch_deg=-2.0), Weather(sun_azimuth_deg=150, sun_elevation_deg=30)),
        ("island_sea", Airport("XISL", madeira, seed=3, terrain=island(madeira)),
         approach_pose(madeira, 5000.0, 3.5, pitch_deg=-3.0), Weather(sun_azimuth_deg=230, sun_elevation_deg=18)),
        ("orthophoto_drape", Airport("XFLD", field, seed=4, buildings=False, trees=False, imagery=field_photo(field)),
         approach_pose(field, 700.0, 5.0, pitch_deg=-9.0), Weather()),
        ("orthophoto_runways_from_photo", Airport("XFLD", field, seed=4, buildings=False, trees=False,
                                                  imagery=field_photo(field), imagery_runways=True),
         approach_pose(field, 700.0, 5.0, pitch_deg=-9.0), Weather()),
    )
    with Renderer() as r:
        for name, airport, pose, weather in shots:
            frame = r.draw(airport, pose, intr, weather)
            Image.fromarray(frame.rgb).save(out / f"{name}.png")
            print(out / f"{name}.png")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/images/g1a"))
