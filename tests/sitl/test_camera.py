import math

import numpy as np
import pytest

from autopilot_stub.state import AircraftState
from sitl.bridges.camera import MOUNT_OFFSETS_M, Mount, body_to_ned, camera_pose_enu, camera_to_body
from sitl.world.model import World, runway_from_ourairports


def _state(world, along, height, roll=0.0, pitch=0.0, yaw_off=0.0):
    lat, lon, alt = world.runway_to_geodetic(along, 0.0, height)
    yaw = math.radians(world.runway.heading_deg + yaw_off)
    return AircraftState(0.0, lat, lon, alt, height, 0, 0, 0, roll, pitch, yaw, 0, 0, 0, 22.0, 0, 0, False)


def test_rotations_are_proper():
    for args in [(0.1, -0.2, 2.0), (0.0, 0.0, 0.0), (-0.5, 0.3, -1.0)]:
        r = body_to_ned(*args)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    c = camera_to_body(-8.0)
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(c) == pytest.approx(1.0)


def test_level_camera_looks_down_the_runway(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    s = _state(world, -1000.0, 100.0)
    pos, rot = camera_pose_enu(world, s, Mount("nose", 0.0, (0.0, 0.0, 0.0)))
    rwy = world.enu_to_runway(pos)
    assert rwy[0] == pytest.approx(-1000.0, abs=1e-3) and rwy[2] == pytest.approx(100.0, abs=0.2)
    boresight = world.enu_to_runway(rot[:, 2])  # direction vectors rotate like points at origin
    np.testing.assert_allclose(boresight, [1.0, 0.0, 0.0], atol=2e-4)  # curvature tilt is ~1e-4 rad
    image_down = world.enu_to_runway(rot[:, 1])
    assert image_down[2] == pytest.approx(-1.0, abs=1e-6)


def test_pitch_and_mount_offset(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    s = _state(world, -500.0, 50.0, pitch=math.radians(-6.0))
    pos, rot = camera_pose_enu(world, s, Mount("nose", -8.0, MOUNT_OFFSETS_M["nose"]))
    bore = world.enu_to_runway(rot[:, 2])
    # Boresight 14 deg below the horizon: aircraft pitch -6 plus mount -8.
    assert math.degrees(math.asin(-bore[2])) == pytest.approx(14.0, abs=0.02)
    # The nose camera is 1.5 m ahead of the CG along the (pitched) body axis.
    rwy = world.enu_to_runway(pos)
    assert rwy[0] == pytest.approx(-500.0 + 1.5 * math.cos(math.radians(6.0)), abs=0.01)


def test_a_runway_point_projects_where_expected(data_dir):
    # Straight-in at 6 deg, camera pitched down by the glide angle: the aim point (on the glide
    # path's extension) lies on the boresight, i.e. at the principal point.
    world = World(runway_from_ourairports("EGFD", "17"))
    d = 1500.0
    h = d * math.tan(math.radians(6.0))
    s = _state(world, 100.0 - d, h)
    pos, rot = camera_pose_enu(world, s, Mount("belly", -6.0, (0.0, 0.0, 0.0)))
    aim = world.runway_to_enu(np.array([100.0, 0.0, 0.0]))
    cam = rot.T @ (aim - pos)
    assert cam[2] > 0
    assert cam[0] / cam[2] == pytest.approx(0.0, abs=1e-3) and cam[1] / cam[2] == pytest.approx(0.0, abs=1e-3)
