import pytest
from scene_runways import EGFD_17

from scenes.geometry import approach_pose
from scenes.lard import camera_attitude_deg, lard_row
from scenes.truth import runway_truth
from scenes.types import CameraIntrinsics


def test_lard_row_units_and_corners():
    intr = CameraIntrinsics.from_fov(1280, 720, 60.0)
    pose = approach_pose(EGFD_17, 1852.0, 3.0, roll_deg=5.0)
    truth = runway_truth(EGFD_17, pose, intr)
    row = lard_row("f0.png", "EGFD", "17", pose, intr, truth)
    assert row["along_track_distance"] == pytest.approx(1.0, abs=1e-4)  # nautical miles
    assert row["height_above_runway"] == pytest.approx(1852 * 0.0524077 * 3.28084, rel=1e-3)  # feet
    assert row["pitch"] == pytest.approx(87.0, abs=1e-3) and row["roll"] == pytest.approx(-5.0, abs=0.02)
    assert row["y_A"] <= row["y_B"] <= row["y_C"] <= row["y_D"]
    heading, _, _ = camera_attitude_deg(pose)
    assert heading == pytest.approx(168.0) and row["yaw"] == pytest.approx(-12.0)
