"""What the renderer leaves out for speed must leave the frame's bytes alone: the weather a frame
does not have (compiled out of the ground and pavement shaders), and the glare where it cannot
change a pixel."""

from __future__ import annotations

import numpy as np
import pytest
from scene_runways import EGFD_17

from scenes import renderer as renderer_module
from scenes import shaders
from scenes.geometry import approach_pose
from scenes.sky_gl import GLARE_VISIBLE, glare_bound, glare_rect
from scenes.types import CameraIntrinsics, Weather

INTR = CameraIntrinsics.from_fov(320, 180, 60.0)


@pytest.mark.parametrize("weather", [Weather(), Weather(visibility_m=2000.0), Weather(night=True)],
                         ids=["clear", "fog", "night"])
def test_features_left_out_change_no_byte(renderer, egfd, monkeypatch, weather):
    pose = approach_pose(EGFD_17, 900.0, 3.0)
    chosen = renderer_module.flat_features(renderer_module.lighting(weather))
    assert chosen == shaders.FlatFeatures(clouds=False, snow=False, wet=False)
    lean = renderer.draw(egfd, pose, INTR, weather, ids=True, depth=True)
    monkeypatch.setattr(renderer_module, "flat_features", lambda lit: shaders.FlatFeatures())
    full = renderer.draw(egfd, pose, INTR, weather, ids=True, depth=True)
    assert np.array_equal(lean.rgb, full.rgb)
    assert np.array_equal(lean.ids, full.ids) and np.array_equal(lean.depth, full.depth)


def test_weather_with_the_features_compiles_them_in():
    lit = renderer_module.lighting(Weather(rain=0.6, snow_cover=0.4, clouds="broken"))
    assert renderer_module.flat_features(lit) == shaders.FlatFeatures(clouds=True, snow=True, wet=True)


@pytest.mark.parametrize("sun", [(8.0, 168.0), (25.0, 150.0), (35.0, 200.0)],
                         ids=["low-sun-ahead", "sun-in-frame", "sun-above-frame"])
def test_glare_drawn_only_where_it_shows_changes_no_byte(renderer, egfd, sun):
    weather = Weather(sun_elevation_deg=sun[0], sun_azimuth_deg=sun[1])
    pose = approach_pose(EGFD_17, 2000.0, 3.0)
    try:
        renderer.glare_crop = False
        everywhere = renderer.draw(egfd, pose, INTR, weather).rgb
    finally:
        renderer.glare_crop = True
    cropped = renderer.draw(egfd, pose, INTR, weather).rgb
    assert np.array_equal(everywhere, cropped)


def test_glare_rect_bounds():
    # no glare, or too faint to lift any pixel by half a step: nothing drawn
    assert glare_rect((0.0, 0.0, 0.0), (100.0, 50.0), 0.0, 320, 180) is None
    assert glare_rect((1e-4, 1e-4, 1e-4), (100.0, 50.0), 0.0, 320, 180) is None
    # a veil over the frame: everywhere
    assert glare_rect((0.5, 0.5, 0.5), (100.0, 50.0), 0.2, 320, 180) == (0, 0, 320, 180)
    # a faint sun far above the frame reaches no pixel; a brighter one reaches the top rows
    assert glare_rect((0.02, 0.02, 0.02), (160.0, -400.0), 0.0, 320, 180) is None
    x0, y0, x1, y1 = glare_rect((0.05, 0.05, 0.05), (160.0, -60.0), 0.0, 320, 180)
    assert (x0, y0, x1) == (0, 0, 320) and 0 < y1 < 180
    # outside the rectangle the bound is below half a step (its edge: reach + a pixel, rounded up)
    reach = (y1 - 2 + 60.0) / 320.0
    assert glare_bound(reach, 0.05, 0.0) < GLARE_VISIBLE <= glare_bound(reach * 0.9, 0.05, 0.0)
