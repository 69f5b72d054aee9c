import numpy as np
import pytest

from scenes.geometry import (
    approach_pose,
    camera_from_world,
    camera_pose_from_aircraft,
    gl_projection,
    project_points,
)
from scenes.types import CameraIntrinsics, RunwayGeometry


def test_gl_projection_matches_opencv_pixels():
    """The renderer's clip matrix and project_points agree on where a point lands (to 1e-6 px)."""
    intr = CameraIntrinsics.from_fov(640, 480, 50.0)
    rwy = RunwayGeometry("27", "09", 45.0, 3000.0, heading_deg=270.0)
    pose = approach_pose(rwy, 2000.0, 3.0, lateral_m=30.0, yaw_offset_deg=2.0, roll_deg=3.0)
    pts = np.array([[-100.0, 20.0, 0.0], [-1500.0, -10.0, 0.0], [-800.0, 40.0, 10.0]])
    uv, z = project_points(pts, pose, intr)
    clip = (gl_projection(intr) @ camera_from_world(pose) @ np.c_[pts, np.ones(3)].T).T
    ndc = clip[:, :2] / clip[:, 3:]
    uv_gl = (ndc + 1) / 2 * [intr.width, intr.height] - 0.5  # window coords → OpenCV pixels
    np.testing.assert_allclose(uv_gl, uv, atol=1e-6)
    assert np.all(z > 0)


def test_level_aircraft_camera_looks_along_heading():
    pose = camera_pose_from_aircraft(np.zeros(3), heading_deg=90.0, pitch_deg=0.0, roll_deg=0.0)
    np.testing.assert_allclose(pose.R[:, 2], [1, 0, 0], atol=1e-12)  # optical axis east
    np.testing.assert_allclose(pose.R[:, 1], [0, 0, -1], atol=1e-12)  # image down = world down
    tilted = camera_pose_from_aircraft(np.zeros(3), 0.0, 0.0, 0.0, mount_pitch_deg=10.0)
    assert tilted.R[2, 2] == pytest.approx(-np.sin(np.radians(10.0)))


def test_approach_pose_puts_threshold_on_the_glide_path():
    intr = CameraIntrinsics.from_fov(1280, 720, 60.0)
    rwy = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)
    pose = approach_pose(rwy, 1000.0, 3.0)
    assert pose.position[2] == pytest.approx(1000.0 * np.tan(np.radians(3.0)))
    uv, _ = project_points(np.zeros((1, 3)), pose, intr)
    np.testing.assert_allclose(uv[0], [intr.cx, intr.cy], atol=1e-6)  # looking at the threshold
