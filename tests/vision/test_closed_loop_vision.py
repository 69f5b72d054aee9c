"""What the closed loop needs of the vision pipeline close in: bounded coasting, one-side
estimates, both sidelines measured at 35-40 degrees from vertical under a drifting tracker box,
and a decision window that is recent and stable."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_synth import Approach, render, up_vector

from vision.decision import Action, DecisionConfig, DecisionMaker, decide
from vision.geometry import body_forward_in_camera, estimate_runway, estimate_runway_one_side
from vision.kalman import KalmanConfig, SidelineKalman
from vision.pipeline import PipelineConfig, VisionPipeline, roi_from_polygon
from vision.types import Detection, Line, Roi, Sideline, Status, Telemetry

BOUND = math.pi / 4


def _track_then_coast(cfg: KalmanConfig, frames: int = 50) -> tuple[SidelineKalman, list[Line | None]]:
    """Both sides measured for 20 frames while the left sideline turns away from vertical at
    0.01 rad/frame towards the 45 degree bound (as it does on short final); then the left is
    unmeasured for ``frames`` frames while the right still is."""
    k = SidelineKalman(cfg)
    for i in range(20):
        k.predict()
        k.update(Line(200.0 - 3.0 * i, 0.55 + 0.01 * i), Line(450.0 + 3.0 * i, -0.55 - 0.01 * i))
    lefts = []
    for _ in range(frames):
        left, _ = k.predict()
        k.update(None, Line(510.0, -0.75))
        lefts.append(left)
    return k, lefts


def test_coasting_side_stays_bounded_and_is_dropped() -> None:
    k, lefts = _track_then_coast(KalmanConfig())
    coasted = [ln for ln in lefts if ln is not None]
    assert coasted, "the side must coast for a while before it is dropped"
    assert all(abs(ln.theta) <= BOUND + 1e-9 for ln in coasted)
    # damped velocity: r moves by at most about twice one frame's velocity (3 px/frame) in all
    r_last = 200.0 - 3.0 * 19
    assert all(abs(ln.r - r_last) < 3 * 3.0 for ln in coasted)
    assert len(coasted) == k.config.drop_after  # forgotten after drop_after unmeasured frames
    assert lefts[-1] is None and k.left is None and k.initialised == [False, True]
    # a new measurement starts the side afresh
    k.predict()
    k.update(Line(150.0, 0.7), Line(510.0, -0.75))
    assert k.left == Line(150.0, 0.7) and k.misses == [0, 0]


def test_undamped_constant_velocity_coasting_runs_away() -> None:
    """The paper's filter as it was: the same history runs past the bound (what the test above guards)."""
    _, lefts = _track_then_coast(KalmanConfig(coast_damping=1.0, theta_bound_deg=None, drop_after=None))
    assert max(abs(ln.theta) for ln in lefts) > 1.2


def test_coasting_never_leaves_the_bound_without_dropping() -> None:
    k, lefts = _track_then_coast(KalmanConfig(drop_after=None), frames=50)
    assert all(ln is not None and abs(ln.theta) <= BOUND + 1e-9 for ln in lefts)
    assert k.misses[0] == 50 and k.misses[1] == 0


@pytest.mark.parametrize("a", [
    Approach(distance_m=600, lateral_m=12, yaw_deg=2),
    Approach(distance_m=300, lateral_m=-20, yaw_deg=-3, roll_deg=4, mount_pitch_deg=8),
    Approach(distance_m=280, lateral_m=30, mount_pitch_deg=8),
])
def test_one_sideline_with_height_and_width_gives_the_offset(a: Approach) -> None:
    f = render(a)
    fwd = body_forward_in_camera(a.mount_pitch_deg)
    both = estimate_runway(f.left, f.right, f.intrinsics, up_vector(a), height_m=a.height_m, forward_cam=fwd)
    for side, line in ((-1, f.left), (1, f.right)):
        est = estimate_runway_one_side(line, side, f.intrinsics, up_vector(a), a.height_m, a.width_m, forward_cam=fwd)
        assert est is not None
        assert est.lateral_offset_m == pytest.approx(a.lateral_m, abs=0.01 * abs(a.lateral_m) + 0.2)
        assert est.heading_error_deg == pytest.approx(a.yaw_deg, abs=0.05)
        assert est.sigma_left == pytest.approx(both.sigma_left, abs=0.02)
        assert est.sigma_right == pytest.approx(both.sigma_right, abs=0.02)
    with pytest.raises(ValueError, match="side"):
        estimate_runway_one_side(f.left, 0, f.intrinsics, up_vector(a), a.height_m, a.width_m)
    assert estimate_runway_one_side(f.left, -1, f.intrinsics, up_vector(a), 0.0, a.width_m) is None


def _erase_left_half(image: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Paint everything left of the runway's centre line flat asphalt grey over the runway's rows:
    the left sideline is gone (as under a patch of snow or a wing shadow), the right untouched."""
    out = image.copy()
    near, far = (polygon[0] + polygon[1]) / 2, (polygon[2] + polygon[3]) / 2
    v0, v1 = int(max(0, polygon[:, 1].min() - 15)), int(min(image.shape[0], polygon[:, 1].max() + 15))
    grey = np.median(image[int(near[1]) - 3, int(polygon[0, 0]) + 8:int(polygon[1, 0]) - 8], axis=0)
    for v in range(v0, v1):
        t = (v - near[1]) / (far[1] - near[1])
        u = int(near[0] + t * (far[0] - near[0])) - 2
        out[v, :max(0, u)] = grey
    return out


def test_one_side_unmeasured_estimate_from_the_other_and_confidence_halves() -> None:
    width = 45.0
    seq = [Approach(distance_m=420 - 6 * k, lateral_m=8.0, yaw_deg=1.0, mount_pitch_deg=8) for k in range(22)]
    frames = [render(a) for a in seq]
    pipe = VisionPipeline(PipelineConfig(runway_width_m=width, mount_pitch_deg=8.0), None, frames[0].intrinsics)
    dets = []
    for i, f in enumerate(frames):
        img = f.image if i < 6 else _erase_left_half(f.image, f.polygon)
        dets.append(pipe.process(img, f.telemetry, roi=roi_from_polygon(f.polygon, 640, 360)))
    assert all(d.measured_left is not None and d.measured_right is not None for d in dets[:6])
    assert all(d.measured_left is None and d.measured_right is not None for d in dets[6:])
    trust = pipe.config.trust_frames
    for d, f in zip(dets[6 + trust + 1:], frames[6 + trust + 1:], strict=True):
        # the left has not been measured for more than trust_frames: the estimate is the right's
        assert d.lateral_offset_m == pytest.approx(f.approach.lateral_m, abs=1.5)
        assert d.heading_error_deg == pytest.approx(f.approach.yaw_deg, abs=1.0)
        assert d.confidence == pytest.approx(0.5, abs=1e-9)
        assert d.left is None or abs(d.left.line.theta) <= BOUND
    assert "left sideline unmeasured" in dets[6 + trust + 1].note
    drop = pipe.kalman.config.drop_after
    assert dets[6 + drop + 1].left is None and dets[-1].right is not None  # forgotten, not coasted on


@pytest.fixture(scope="module")
def short_final() -> list:
    """30 m above the runway on a 6 degree glide, nose camera 8 degrees down: sidelines 35-40 degrees
    from vertical, as at the decision height."""
    return [render(Approach(distance_m=292 - 2.3 * k, glide_deg=6.0, mount_pitch_deg=8.0)) for k in range(8)]


def _drifted(roi: Roi, du: float, dv: float) -> Roi:
    """The polygon carried by a CSRT box that drifted by (du, dv) px."""
    return roi_from_polygon(roi.polygon + np.array([du, dv]), 640, 360)


@pytest.mark.parametrize("mask_from_prior", [True, False])
def test_low_height_both_sidelines_measured_under_a_drifting_box(short_final, mask_from_prior: bool) -> None:
    f0 = short_final[0]
    assert 35.0 <= math.degrees(f0.left.theta) <= 40.0 and -40.0 <= math.degrees(f0.right.theta) <= -35.0
    pipe = VisionPipeline(PipelineConfig(mask_from_prior=mask_from_prior, runway_width_m=45.0, mount_pitch_deg=8.0),
                          None, f0.intrinsics)
    first = pipe.process(f0.image, f0.telemetry, roi=roi_from_polygon(f0.polygon, 640, 360))
    assert first.measured_left is not None and first.measured_right is not None
    dets = [pipe.process(f.image, f.telemetry, roi=_drifted(roi_from_polygon(f.polygon, 640, 360), 3.0, 10.0))
            for f in short_final[1:]]
    both = [d.measured_left is not None and d.measured_right is not None for d in dets]
    if not mask_from_prior:
        # the mask of the drifted polygon alone cuts the left sideline out: what went wrong in the loop
        assert not any(d.measured_left is not None for d in dets)
        return
    assert all(both)
    for d, f in zip(dets, short_final[1:], strict=True):
        v = float(f.polygon[:, 1].mean())
        assert abs(d.measured_left.u_at(v) - f.left.u_at(v)) < 2.5
        assert abs(d.measured_right.u_at(v) - f.right.u_at(v)) < 2.5
        assert abs(d.measured_left.theta - f.left.theta) < math.radians(1.5)
        assert abs(d.measured_right.theta - f.right.theta) < math.radians(1.5)
        assert d.lateral_offset_m == pytest.approx(0.0, abs=1.0) and d.confidence == pytest.approx(1.0)


# The decision window -----------------------------------------------------------------------

CFG = DecisionConfig(window_frames=10)
SIDE = Sideline(Line(100.0, 0.3))


def _det(i: int, off: float = 0.5, head: float = 0.2, found: bool = True) -> Detection:
    if not found:
        return Detection(i, Status.LOST, 0.0)
    return Detection(i, Status.TRACKING, 0.9, left=SIDE, right=SIDE, lateral_offset_m=off, heading_error_deg=head)


def test_drifting_estimate_aborts_even_with_a_median_within_limits() -> None:
    ramp = [_det(i, off=-4.5 + i) for i in range(10)]  # a coasting filter sweeping across the runway
    d = decide(ramp, CFG, 29.0)
    assert abs(d.lateral_offset_m) < CFG.max_lateral_offset_m
    assert d.action is Action.ABORT and any("unstable" in r for r in d.reasons), d.reasons
    steady = [_det(i, off=0.5 + 0.3 * (-1) ** i) for i in range(10)]
    assert decide(steady, CFG, 29.0).action is Action.LAND


def test_window_is_what_was_seen_just_before_the_decision_height() -> None:
    dm = DecisionMaker(CFG)
    for i in range(10):  # a good window, but long ago: the video then stopped for 5 s
        dm.update(_det(i), Telemetry(height_above_runway_m=60.0 - i, time_s=100.0 + 0.1 * i))
    d = dm.update(_det(10), Telemetry(height_above_runway_m=29.8, time_s=106.0))
    assert d is not None and d.action is Action.ABORT
    assert any("older than 3 s" in r for r in d.reasons), d.reasons
    dm2 = DecisionMaker(CFG)
    for i in range(11):
        out = dm2.update(_det(i), Telemetry(height_above_runway_m=40.0 - i, time_s=100.0 + 0.1 * i))
    assert out is not None and out.action is Action.LAND and out.frame_index == 10


def _missing_bank_run(frames: list, **cfg: object) -> tuple[list, list]:
    """``frames`` through a pipeline whose reference bank finds the runway in the first frame
    only (re-detection every 3 frames), and the re-detection calls made."""
    from vision_synth import reference_bank

    from vision.roi import RoiResult
    from vision.tracker import TrackerConfig

    pipe = VisionPipeline(PipelineConfig(tracker=TrackerConfig(redetect_every=3), track_through_failures=2, **cfg),
                          reference_bank(), frames[0].intrinsics)
    real_detect = pipe.detector.detect
    calls: list[int] = []

    def detect(img):
        calls.append(len(calls))
        return real_detect(img) if len(calls) == 1 else RoiResult(None, "forced miss", (), (), 0, {})

    pipe.detector.detect = detect
    return [pipe.process(f.image, f.telemetry) for f in frames], calls


def test_failed_redetection_tracks_on_a_limited_number_of_times() -> None:
    """Close in and off the centreline the reference bank stops matching while CSRT still follows
    the runway: a failed periodic re-detection keeps tracking, ``track_through_failures`` times
    (here with ``confirmed_track_through`` off: every failure counts)."""
    frames = [render(Approach(distance_m=700 - 10 * k, lateral_m=5.0, glide_deg=5.5)) for k in range(11)]
    dets, calls = _missing_bank_run(frames, confirmed_track_through=False)
    statuses = [d.status for d in dets]
    assert statuses[0] is Status.DETECTING
    assert statuses[1:10] == [Status.TRACKING] * 9, statuses
    assert [i for i, d in enumerate(dets) if "re-detection failed" in d.note] == [4, 7]
    assert all(d.measured_left is not None and d.measured_right is not None for d in dets[:10])
    assert statuses[10] is Status.COASTING and "runway not found: forced miss" in dets[10].note
    assert len(calls) == 4  # frames 0, 4, 7 and 10: a failed re-detection is retried redetect_every frames later


def test_sidelines_measured_on_every_frame_carry_the_track_through_failed_redetections() -> None:
    """Close in the bank stops matching at all while the runway fills the crop: with both
    sidelines measured on every tracked frame, failed re-detections do not count against
    ``track_through_failures``, and the track goes on (the same frames drop it at frame 10 with
    every failure counted, above)."""
    frames = [render(Approach(distance_m=700 - 10 * k, lateral_m=5.0, glide_deg=5.5)) for k in range(17)]
    dets, calls = _missing_bank_run(frames)
    assert [d.status for d in dets[1:]] == [Status.TRACKING] * 16, [d.status for d in dets]
    assert [i for i, d in enumerate(dets) if "re-detection failed" in d.note] == [4, 7, 10, 13, 16]
    assert all(d.measured_left is not None and d.measured_right is not None for d in dets)
    assert len(calls) == 6


def test_a_missed_sideline_makes_the_next_failed_redetection_count() -> None:
    """A tracked frame without both sidelines ends the confirmation: the failures after the frames
    blurred past any edge count, and the RoI is dropped once they reach the limit."""
    import dataclasses

    import cv2

    frames = [render(Approach(distance_m=700 - 10 * k, lateral_m=5.0, glide_deg=5.5)) for k in range(14)]
    blurred = (2, 5, 8, 11)  # one frame in each interval between re-detections
    for k in blurred:
        frames[k] = dataclasses.replace(frames[k], image=cv2.GaussianBlur(frames[k].image, (0, 0), 6.0))
    dets, _ = _missing_bank_run(frames)
    assert all(dets[k].measured_left is None or dets[k].measured_right is None for k in blurred)
    notes = [i for i, d in enumerate(dets) if "re-detection failed" in d.note]
    assert notes == [4, 7], [(d.status, d.note) for d in dets]
    assert dets[10].status is not Status.TRACKING and "runway not found: forced miss" in dets[10].note
