import numpy as np
import pytest
from scene_runways import EGFD_17, KSEA_16L

from scenes.geometry import approach_pose
from scenes.truth import clip_segment_to_image, runway_truth, sort_corners_lard
from scenes.types import CameraIntrinsics, CameraModel

INTR = CameraIntrinsics.from_fov(1280, 720, 60.0)


def test_corner_names_follow_lard_order():
    t = runway_truth(KSEA_16L, approach_pose(KSEA_16L, 3000.0, 3.0), INTR)
    a, b, c, d = t.corners_px
    assert a[1] <= b[1] <= c[1] <= d[1]  # sorted by y
    assert a[0] < b[0] and c[0] < d[0]  # far pair and near pair, each left to right
    assert d[1] - b[1] > 10  # the near (threshold) pair is lower in the image
    assert set(t.corners()) == {"A", "B", "C", "D"}


def test_sort_corners_tie_breaks_on_x_and_checks_shape():
    c = np.array([[5.0, 1.0], [1.0, 1.0], [3.0, 0.0], [0.0, 9.0]])
    np.testing.assert_array_equal(sort_corners_lard(c), [[3, 0], [1, 1], [5, 1], [0, 9]])
    with pytest.raises(ValueError, match="shape"):
        sort_corners_lard(np.zeros((3, 2)))


def test_distance_and_angles_to_threshold():
    pose = approach_pose(EGFD_17, 2000.0, 3.0, lateral_m=50.0)
    t = runway_truth(EGFD_17, pose, INTR)
    assert t.along_track_distance_m == pytest.approx(2000.0)
    assert t.cross_track_m == pytest.approx(50.0)
    assert t.vertical_path_angle_deg == pytest.approx(3.0)
    assert t.lateral_path_angle_deg == pytest.approx(np.degrees(np.arctan2(50, 2000)))
    assert t.slant_distance_m == pytest.approx(np.sqrt(2000**2 + 50**2 + t.height_above_threshold_m**2))


def test_sidelines_are_clipped_to_the_image():
    seg = clip_segment_to_image(np.array([-100.0, 50.0]), np.array([100.0, 50.0]), 64, 48)
    assert seg is None  # the row v = 50 is below a 48-row image
    assert clip_segment_to_image(np.array([-100.0, 50.0]), np.array([100.0, 50.0]), 64, 48) is None
    seg = clip_segment_to_image(np.array([-10.0, 10.0]), np.array([30.0, 10.0]), 64, 48)
    np.testing.assert_allclose(seg, [[-0.5, 10.0], [30.0, 10.0]])
    # over the runway, 200 m past the threshold: the sidelines leave the bottom of the frame
    t = runway_truth(EGFD_17, approach_pose(EGFD_17, -200.0, 3.0, aim_along_m=500.0), INTR)
    for s in (t.left_sideline_px, t.right_sideline_px):
        assert s is not None
        assert np.all((s[:, 1] >= -0.5) & (s[:, 1] <= INTR.height - 0.5))
    assert 0.0 < t.visible_fraction < 1.0


def test_nose_mount_occludes_at_a_shallow_level_attitude():
    level = approach_pose(EGFD_17, 800.0, 4.0, pitch_deg=0.0)
    nose = runway_truth(EGFD_17, level, INTR, CameraModel(mount="nose"))
    belly = runway_truth(EGFD_17, approach_pose(EGFD_17, 800.0, 4.0), INTR, CameraModel(mount="belly"))
    assert nose.occluded and nose.unoccluded_fraction < nose.visible_fraction
    assert not belly.occluded and belly.visible_fraction == pytest.approx(1.0)
