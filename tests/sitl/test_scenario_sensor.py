"""Scenario camera fields for the lens, the sensor, compression and the windscreen: validated with
clear errors, and carried by the bridge into scenes' intrinsics and image model."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from sitl.bridges import scenes as bridge
from sitl.config.scenario import Camera


def test_fisheye_grey_low_resolution_camera_reaches_scenes() -> None:
    cam = Camera(width_px=320, height_px=240, supersample=3, lens="fisheye", hfov_deg=110.0,
                 k1=-0.02, k4=0.001, sensor="grey", compression="h264:400", fps=25.0, windscreen=True, wiper=True)
    intr = bridge.intrinsics_for(cam)
    assert (intr.width, intr.height, intr.model) == (320, 240, "fisheye")
    assert intr.dist_coeffs.tolist() == [-0.02, 0.0, 0.0, 0.001]
    assert intr.hfov_deg == pytest.approx(110.0)
    model = bridge.camera_model_for(cam, time_s=0.75)
    assert (model.supersample, model.sensor, model.compression, model.frame_rate_hz) == (3, "grey", "h264:400", 25.0)
    assert model.windscreen and model.wiper_phase == pytest.approx(0.5)
    assert bridge.camera_model_for(Camera()).wiper_phase is None
    assert bridge.intrinsics_for(Camera(k1=-0.1, p1=0.001, k3=0.01)).model == "brown"


@pytest.mark.parametrize(("fields", "message"), [
    ({"supersample": 4, "width_px": 1280, "height_px": 720}, "at most 4096"),
    ({"compression": "jpeg:0"}, "compression must be"),
    ({"compression": "h264"}, "compression must be"),
    ({"wiper": True}, "wiper needs windscreen"),
    ({"lens": "fisheye", "hfov_deg": 170.0}, "off the axis"),
    ({"lens": "fisheye", "p1": 0.01}, "no tangential"),
    ({"lens": "pinhole", "k1": 0.1}, "no distortion coefficients"),
    ({"k4": 0.1}, "k4 is a fisheye coefficient"),
    ({"hfov_deg": 160.0}, "must be < 150"),
    ({"sensor": "ir"}, "sensor"),
])
def test_bad_camera_fields_name_the_problem(fields, message) -> None:
    with pytest.raises(ValidationError, match=message):
        Camera(**fields)
