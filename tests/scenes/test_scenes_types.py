import numpy as np
import pytest

from scenes.types import CameraIntrinsics, CameraModel, CameraPose, RunwayGeometry, Weather


def test_intrinsics_from_fov_gives_centred_square_pixels():
    k = CameraIntrinsics.from_fov(1280, 720, 60.0)
    assert k.fx == pytest.approx(640 / np.tan(np.radians(30)))
    assert k.K.shape == (3, 3) and k.K[0, 2] == pytest.approx(639.5) and k.K[1, 2] == pytest.approx(359.5)
    assert k.hfov_deg == pytest.approx(60.0)


def test_koschmieder_beta():
    assert Weather(visibility_m=1000.0).beta_per_m == pytest.approx(3.912e-3)


@pytest.mark.parametrize("kwargs", [{"visibility_m": -5.0}, {"visibility_m": 0.0}, {"rain": 1.5}, {"overcast": -0.1}])
def test_weather_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        Weather(**kwargs)


def test_pose_rejects_wrong_shapes_and_non_rotations():
    with pytest.raises(ValueError, match="shape"):
        CameraPose.from_arrays(np.zeros(2), np.eye(3))
    with pytest.raises(ValueError, match="shape"):
        CameraPose.from_arrays(np.zeros(3), np.eye(4))
    with pytest.raises(ValueError, match="rotation"):
        CameraPose.from_arrays(np.zeros(3), 2 * np.eye(3))


def test_runway_and_model_validation():
    with pytest.raises(ValueError, match="width_m"):
        RunwayGeometry("09", "27", -3.0, 1000.0)
    with pytest.raises(ValueError, match="displaced"):
        RunwayGeometry("09", "27", 30.0, 1000.0, displaced_threshold_m=1200.0)
    with pytest.raises(ValueError, match="surface"):
        RunwayGeometry("09", "27", 30.0, 1000.0, surface="ice")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mount"):
        CameraModel(mount="tail")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="msaa"):
        CameraModel(msaa_samples=3)


def test_runway_frame_axes():
    r = RunwayGeometry("09", "27", 30.0, 1000.0, heading_deg=90.0)
    np.testing.assert_allclose(r.axis_enu, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r.right_enu, [0, -1, 0], atol=1e-12)  # right of east is south
    np.testing.assert_allclose(r.to_enu(np.array(100.0), np.array(5.0)), [100, -5, 0], atol=1e-9)
