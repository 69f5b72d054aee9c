import numpy as np
import pytest
from scene_runways import EGFD_17, KSEA_16L

from scenes.geometry import approach_pose, project_points
from scenes.truth import clip_segment_to_image, runway_truth, sort_corners_lard
from scenes.types import CameraIntrinsics, CameraModel
from vision import lens as vision_lens
from vision.types import Intrinsics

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


# Distorted lenses: the truth's segments in the undistorted image ---------------------------------

BROWN_90 = CameraIntrinsics.from_fov(1280, 720, 90.0, -0.21, 0.05, p1=0.0012, p2=-0.0008, k3=-0.004)
FISHEYE_140 = CameraIntrinsics.from_fov(640, 480, 140.0, -0.02, 0.004, k3=-0.001, k4=0.0002, model="fisheye")
# on the approach, over the threshold and past it looking down and to the left: sidelines through
# the curved part of the view (and one whose near end is behind the camera, clipped at the near plane)
LENS_POSES = [
    approach_pose(EGFD_17, 500.0, 6.0, lateral_m=-60.0, yaw_offset_deg=25.0, pitch_deg=-12.0),
    approach_pose(EGFD_17, 150.0, 6.0, pitch_deg=-15.0, yaw_offset_deg=10.0),
    approach_pose(EGFD_17, -300.0, 4.0, aim_along_m=700.0, pitch_deg=-20.0, yaw_offset_deg=-20.0),
]


def _pinhole(intr: CameraIntrinsics) -> CameraIntrinsics:
    return CameraIntrinsics(intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)


def _pinhole_line_distance_px(pts: np.ndarray, a_enu: np.ndarray, b_enu: np.ndarray, pose, intr) -> np.ndarray:
    """Distances (px) of ``pts`` from the pinhole (same K) image of the 3-D line through a and b
    (both in front of the camera)."""
    uv, z = project_points(np.stack([a_enu, b_enu]), pose, _pinhole(intr))
    assert np.all(z > 1.0)
    d = uv[1] - uv[0]
    normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    return np.abs((pts - uv[0]) @ normal)


@pytest.mark.parametrize("intr", [BROWN_90, FISHEYE_140], ids=["brown", "fisheye"])
@pytest.mark.parametrize("pose", LENS_POSES, ids=["approach-off-axis", "threshold", "past"])
def test_undistorted_segments_lie_on_the_pinhole_image_of_the_3d_line(intr, pose):
    t = runway_truth(EGFD_17, pose, intr)
    h = EGFD_17.width_m / 2
    lines = {"left_sideline": -h, "right_sideline": h, "centreline": 0.0}
    bent = 0.0
    for name, across in lines.items():
        seg, und = getattr(t, f"{name}_px"), getattr(t, f"{name}_und_px")
        assert (seg is None) == (und is None)
        if seg is None:
            continue
        # two points of the 3-D line well ahead of the camera (the line itself, not its visible part)
        a, b = EGFD_17.to_enu(np.array([1500.0, 2000.0]), np.array([across, across]))
        assert float(_pinhole_line_distance_px(und, a, b, pose, intr).max()) < 0.05
        # the same ends OpenCV's undistortion gives (the vision side's lens): one lens model
        vi = Intrinsics(intr.K, intr.dist_coeffs, intr.width, intr.height, intr.model)
        np.testing.assert_allclose(vision_lens.undistort_points(seg, vi), und, atol=0.01)
        bent = max(bent, float(np.abs(und - seg).max()))
    assert t.left_sideline_und_px is not None and t.right_sideline_und_px is not None
    assert bent > 3.0  # the undistorted ends are not the distorted ones: the test has teeth


def test_pinhole_truth_has_no_undistorted_segments():
    t = runway_truth(EGFD_17, LENS_POSES[1], INTR)
    assert t.left_sideline_px is not None and t.centreline_px is not None
    assert t.left_sideline_und_px is None and t.right_sideline_und_px is None and t.centreline_und_px is None
