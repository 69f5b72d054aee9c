"""The terrain's own shadows: a ridge shades what lies behind it from a low sun, and nothing else."""

from __future__ import annotations

import math

import numpy as np
from scene_runways import EGFD_17

from scenes.geometry import approach_pose
from scenes.terrain_shadow import sun_visibility
from scenes.types import Airport, CameraIntrinsics, SurfaceId, TerrainGrid, Weather

# a ridge 1,000 m high running north-south 3 km east of the origin (flat ground elsewhere)
E = np.arange(-10_000.0, 10_001.0, 100.0)
EE, NN = np.meshgrid(E, E)
RIDGE = TerrainGrid((1000.0 * np.clip(1.0 - np.abs(EE - 3000.0) / 500.0, 0.0, 1.0)).astype(np.float32),
                    -10_000.0, -10_000.0, 100.0)


def _sun(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.cos(e) * math.sin(a), math.cos(e) * math.cos(a), math.sin(e)])


def test_a_ridge_shades_the_ground_before_it_from_a_low_sun_behind_it():
    origin = np.array([[0.0, 0.0, 0.0]])
    # the ridge's top is atan(1000 / 3000) = 18.4 degrees above the origin's horizon, due east
    assert sun_visibility(RIDGE, origin, _sun(10.0, 90.0))[0] == 0.0
    assert sun_visibility(RIDGE, origin, _sun(30.0, 90.0))[0] == 1.0
    assert sun_visibility(RIDGE, origin, _sun(10.0, 270.0))[0] == 1.0  # the sun behind the viewer
    # the sun's disc half behind the ridge's top: half its light
    top = math.degrees(math.atan2(1000.0, 3000.0))
    assert 0.3 < sun_visibility(RIDGE, origin, _sun(top, 90.0))[0] < 0.7
    # far enough west the same low sun clears the ridge again
    far = np.array([[-8000.0, 0.0, 0.0]])
    assert sun_visibility(RIDGE, far, _sun(10.0, 90.0))[0] == 1.0  # 1000 / 11000 m: 5.2 degrees


def test_flat_ground_or_night_casts_no_shadow():
    flat = TerrainGrid(np.zeros((3, 3), np.float32), 0.0, 0.0, 100.0)
    pts = np.array([[0.0, 0.0, 0.0], [50.0, 50.0, 0.0]])
    assert np.all(sun_visibility(flat, pts, _sun(2.0, 90.0)) == 1.0)
    assert np.all(sun_visibility(RIDGE, pts, _sun(-5.0, 90.0)) == 1.0)


def test_the_valley_floor_in_a_ridges_shadow_is_darker(renderer):
    """EGFD 17 runs south-south-east; a ridge 3 km to its east. With the sun low in the east the
    grass around the runway is in the ridge's shadow, with the same sun in the west it is not."""
    airport = Airport("EGFD", EGFD_17, seed=1, terrain=RIDGE)
    intr = CameraIntrinsics.from_fov(320, 180, 60.0)
    pose = approach_pose(EGFD_17, 800.0, 3.0)
    means = {}
    for name, az in (("east", 90.0), ("west", 270.0)):
        frame = renderer.draw(airport, pose, intr, Weather(sun_elevation_deg=10.0, sun_azimuth_deg=az), ids=True)
        grass = frame.ids == int(SurfaceId.GRASS)
        grass[: intr.height // 2] = False  # the near ground
        assert grass.sum() > 1000
        means[name] = float(frame.rgb[grass].mean())
    assert means["east"] < 0.8 * means["west"]
