"""Sensors and the video link (scenes.sensor) and the windscreen (scenes.windscreen), on real renders."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from scenes import sensor, windscreen
from scenes.geometry import approach_pose
from scenes.truth import runway_truth
from scenes.types import CameraIntrinsics, CameraModel, SurfaceId, Weather

SMALL = CameraIntrinsics.from_fov(160, 120, 60)


@pytest.fixture(scope="module")
def pose(egfd):
    return approach_pose(egfd.runway, 700.0)


def test_compression_specs_parse_or_fail_clearly() -> None:
    assert sensor.parse_compression("none") == ("none", 0.0)
    assert sensor.parse_compression("jpeg:35") == ("jpeg", 35.0)
    assert sensor.parse_compression("h264:800") == ("h264", 800.0)
    for bad in ("jpeg", "jpeg:0", "jpeg:101", "h264:10", "png:3", "", "h264:fast"):
        with pytest.raises(ValueError, match="compression"):
            sensor.parse_compression(bad)
    with pytest.raises(ValueError, match="compression"):
        CameraModel(compression="webp:50")
    with pytest.raises(ValueError, match="sensor"):
        CameraModel(sensor="infrared")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="windscreen"):
        CameraModel(wiper_phase=0.2)


def test_supersampled_frame_is_the_fine_render_averaged_down(renderer, egfd, pose) -> None:
    low = renderer.draw(egfd, pose, SMALL, model=CameraModel(mount="belly", supersample=3), ids=True)
    fine = renderer.draw(egfd, pose, SMALL.scaled(3), model=CameraModel(mount="belly"), ids=True)
    assert low.rgb.shape == (120, 160, 3) and low.ids.shape == (120, 160)
    np.testing.assert_array_equal(low.rgb, cv2.resize(fine.rgb, (160, 120), interpolation=cv2.INTER_AREA))
    np.testing.assert_array_equal(low.ids, fine.ids[1::3, 1::3])
    # the truth in sensor pixels agrees with the fine camera's, scaled: pixel centres line up
    t_low = runway_truth(egfd.runway, pose, SMALL)
    t_fine = runway_truth(egfd.runway, pose, SMALL.scaled(3))
    np.testing.assert_allclose(t_fine.corners_px, 3 * t_low.corners_px + 1.0, atol=1e-9)


def test_grey_sensor_gives_the_luma_in_every_channel(renderer, egfd, pose) -> None:
    colour = renderer.draw(egfd, pose, SMALL, model=CameraModel(mount="belly"))
    grey = renderer.draw(egfd, pose, SMALL, model=CameraModel(mount="belly", sensor="grey"))
    assert np.array_equal(grey.rgb[..., 0], grey.rgb[..., 1]) and np.array_equal(grey.rgb[..., 1], grey.rgb[..., 2])
    np.testing.assert_array_equal(grey.rgb[..., 0], cv2.cvtColor(colour.rgb, cv2.COLOR_RGB2GRAY))
    noisy = renderer.draw(egfd, pose, SMALL, model=CameraModel(mount="belly", sensor="grey", noise_sigma=4.0), seed=5)
    assert np.array_equal(noisy.rgb[..., 0], noisy.rgb[..., 2])  # one noise per pixel on a mono sensor
    assert 2.0 < float(np.std(noisy.rgb[..., 0].astype(float) - grey.rgb[..., 0])) < 6.0


@pytest.mark.parametrize(("low", "high"), [("jpeg:10", "jpeg:90"), ("h264:150", "h264:3000")])
def test_compression_is_deterministic_and_costs_more_at_lower_rates(renderer, egfd, pose, low, high) -> None:
    intr = CameraIntrinsics.from_fov(320, 240, 60)
    clean = renderer.draw(egfd, pose, intr, model=CameraModel(mount="belly")).rgb.astype(float)
    err = {}
    for spec in (low, high):
        a = renderer.draw(egfd, pose, intr, model=CameraModel(mount="belly", compression=spec)).rgb
        b = renderer.draw(egfd, pose, intr, model=CameraModel(mount="belly", compression=spec)).rgb
        assert np.array_equal(a, b), f"{spec} must be deterministic"
        err[spec] = float(np.abs(a - clean).mean())
    assert 0.0 < err[high] < err[low] < 20.0


def test_windscreen_reflection_rain_and_wiper(renderer, egfd, pose) -> None:
    intr = CameraIntrinsics.from_fov(320, 180, 60)
    belly = CameraModel(mount="belly")
    clear = renderer.draw(egfd, pose, intr, model=belly).rgb.astype(int)
    dry = renderer.draw(egfd, pose, intr, model=CameraModel(mount="belly", windscreen=True)).rgb.astype(int)
    lift = dry - clear
    assert lift.min() >= 0  # a reflection only adds light
    assert lift[120:].mean() > 3 * max(lift[:60].mean(), 0.05)  # the cockpit mirrors into the lower view

    wet = Weather(rain=0.8, seed=4)
    base = renderer.draw(egfd, pose, intr, wet, belly, seed=1).rgb.astype(int)
    rainy = renderer.draw(egfd, pose, intr, wet, CameraModel(mount="belly", windscreen=True), seed=1).rgb
    again = renderer.draw(egfd, pose, intr, wet, CameraModel(mount="belly", windscreen=True), seed=1).rgb
    assert np.array_equal(rainy, again)
    assert not np.array_equal(rainy, base)
    # the water alone: the same glass with and without rain on it
    img = base.astype(np.uint8)
    with_rain, _ = windscreen.apply_windscreen(img, rain=0.8, seed=4, frame_seed=1, cockpit_light=0.5, wiper_phase=None)
    no_rain, _ = windscreen.apply_windscreen(img, rain=0.0, seed=4, frame_seed=1, cockpit_light=0.5, wiper_phase=None)
    streaked = (np.abs(with_rain.astype(int) - no_rain).max(axis=2) > 12).mean()
    assert 0.01 < streaked < 0.5
    moved, _ = windscreen.apply_windscreen(img, rain=0.8, seed=4, frame_seed=2, cockpit_light=0.5, wiper_phase=None)
    assert not np.array_equal(moved, with_rain)  # the water runs on between frames

    model = CameraModel(mount="belly", windscreen=True, wiper_phase=0.25)  # blade upright, left half just swept
    f = renderer.draw(egfd, pose, intr, wet, model, ids=True, seed=1)
    blade, wetness = windscreen.wiper(intr.width, intr.height, 0.25)
    on = blade >= 0.5
    assert on.sum() > 100 and np.all(f.ids[on] == SurfaceId.AIRFRAME)
    assert np.all(f.rgb[on] < 60)  # the blade is dark
    ang = windscreen._pixel_angles(intr.width, intr.height)[0]
    assert wetness[(ang < -20) & (ang > -70)].mean() < 0.5 < wetness[(ang > 20) & (ang < 70)].mean()
