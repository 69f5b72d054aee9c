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
from scenes.sky_gl import GLARE_VISIBLE, core_bound, glare_of, glare_rects, halo_bound, sun_behind_clouds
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


def test_glare_rects_bounds():
    # no glare, or too faint to lift any pixel by half a step: nothing drawn
    assert glare_rects((0.0, 0.0, 0.0), (100.0, 50.0), 0.0, 320, 180) == (None, None)
    assert glare_rects((1e-4, 1e-4, 1e-4), (100.0, 50.0), 0.0, 320, 180) == (None, None)
    # a veil over the frame: the halo part everywhere
    assert glare_rects((0.5, 0.5, 0.5), (100.0, 50.0), 0.2, 320, 180)[0] == (0, 0, 320, 180)
    # a faint sun far above the frame reaches no pixel; a brighter one reaches the top rows
    assert glare_rects((0.02, 0.02, 0.02), (160.0, -400.0), 0.0, 320, 180) == (None, None)
    halo, core = glare_rects((0.05, 0.05, 0.05), (160.0, -60.0), 0.0, 320, 180)
    x0, y0, x1, y1 = halo
    assert (x0, y0, x1) == (0, 0, 320) and 0 < y1 < 180
    # outside the rectangle the bound is below half a step (its edge: reach + a pixel, rounded up)
    reach = (y1 - 2 + 60.0) / 320.0
    assert halo_bound(reach, 0.05, 0.0) < GLARE_VISIBLE <= halo_bound(reach * 0.9, 0.05, 0.0)
    # the core and star fall off faster: a smaller rectangle, or none
    assert core is None or core[3] < y1
    assert core_bound(60.0 / 320.0, 0.05) < GLARE_VISIBLE or core is not None


def test_glare_follows_its_law(renderer, egfd, monkeypatch):
    """The glare drawn (the frame with it minus the frame without) is the law of
    ``GLARE_HALO_VS`` + ``GLARE_CORE_FS`` evaluated per pixel, within an 8-bit step where the
    frame is not saturated: the halo carried per vertex on its grid loses nothing visible."""
    weather = Weather(sun_elevation_deg=10.0, sun_azimuth_deg=160.0)
    pose = approach_pose(EGFD_17, 2000.0, 3.0)
    intr = CameraIntrinsics.from_fov(640, 360, 60.0)
    lit = sun_behind_clouds(renderer_module.lighting(weather), pose)
    glare, (su, sv) = glare_of(lit, pose, intr)
    assert max(glare) > 0.3 and 0 < su < 640  # the sun in the frame, bright
    with_glare = renderer.draw(egfd, pose, intr, weather).rgb.astype(int)
    monkeypatch.setattr(renderer_module, "glare_of", lambda *a: ((0.0, 0.0, 0.0), (0.0, 0.0)))
    without = renderer.draw(egfd, pose, intr, weather).rgb.astype(int)
    v, u = np.mgrid[0:360, 0:640]
    d = np.stack([(u - su) / 640.0, (v - sv) / 640.0])
    r = np.maximum(np.hypot(*d), 1e-4)
    c = d[0] / r
    s = np.abs(4 * c ** 3 - 3 * c) ** 64
    law = (0.5 / (1 + r * r / 0.000225) + 0.10 / (1 + r * r / 0.04) + 0.25 * s * np.exp(-9 * r) + 0.03 + lit.veil)
    expected = np.stack([law * g for g in glare], axis=-1) * 255.0
    open_px = with_glare < 254  # not clipped at white
    err = np.abs((with_glare - without) - expected)[open_px]
    assert np.percentile(err, 99.9) <= 1.5 and err.max() <= 2.5
