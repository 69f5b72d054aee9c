"""RoI by matching against the reference bank: polygon recovered, degenerate results rejected."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import vision_synth
from vision_synth import Approach, reference_bank, render

from vision.geometry import polygon_iou
from vision.roi import RoiConfig, RoiDetector
from vision.types import Roi

TARGETS = [
    Approach(distance_m=1100, lateral_m=15, yaw_deg=1.5, glide_deg=5.0),
    Approach(distance_m=700, lateral_m=-15, yaw_deg=-2.0, glide_deg=4.0, roll_deg=3.0),
]


@pytest.mark.parametrize("detector", ["surf", "sift", "orb"])
def test_polygon_recovered_from_references_at_other_poses(detector: str) -> None:
    bank = reference_bank(detector=detector)
    det = RoiDetector(bank, RoiConfig())
    for a in TARGETS:
        f = render(a, seed=0)
        res = det.detect(f.image)
        assert res.roi is not None, res.reason
        iou = polygon_iou(res.roi.polygon, f.polygon)
        assert iou > 0.8, (detector, a, iou, res.inliers)
        assert res.roi.inliers >= RoiConfig().min_inliers
        x, y, w, h = res.roi.bbox
        assert x <= f.polygon[:, 0].min() + 3 and x + w >= f.polygon[:, 0].max() - 3
        # the winner is the reference with most inliers, among those fitted
        assert res.roi.reference == int(np.argmax(res.inliers))


def test_magsac_also_recovers_the_polygon() -> None:
    f = render(TARGETS[0], seed=0)
    res = RoiDetector(reference_bank(), RoiConfig(method="magsac")).detect(f.image)
    assert res.roi is not None and polygon_iou(res.roi.polygon, f.polygon) > 0.8


def test_no_runway_is_not_found_with_a_reason() -> None:
    rng = np.random.default_rng(3)
    noise = rng.integers(0, 255, (360, 640, 3), dtype=np.uint8)  # nothing of the airfield in it
    res = RoiDetector(reference_bank()).detect(noise)
    assert res.roi is None and res.reason and "ok" != res.reason
    sky = np.full((360, 640, 3), 200, np.uint8)
    res = RoiDetector(reference_bank()).detect(sky)
    assert res.roi is None and "ratio-test matches" in res.reason


def test_degenerate_homographies_are_rejected() -> None:
    det = RoiDetector(reference_bank())
    ref = det.bank.references[0]
    ok, why = det.check_homography(np.eye(3), 0, 100, 120, 640, 360)
    assert ok is not None and why == "ok"
    np.testing.assert_allclose(ok.polygon, ref.polygon)
    mirror = np.array([[-1.0, 0, 639], [0, 1, 0], [0, 0, 1]])
    assert "mirrors" in det.check_homography(mirror, 0, 100, 120, 640, 360)[1]
    cy = ref.polygon[:, 1].mean()  # a horizon through the runway: part of it goes behind the camera
    through = np.array([[1.0, 0, 0], [0, 1, 0], [0, -1 / cy, 1]])
    assert "infinity" in det.check_homography(through, 0, 100, 120, 640, 360)[1]
    assert "inliers" in det.check_homography(np.eye(3), 0, 5, 120, 640, 360)[1]
    assert "inlier ratio" in det.check_homography(np.eye(3), 0, 20, 200, 640, 360)[1]
    far = np.array([[1.0, 0, 5000], [0, 1, 0], [0, 0, 1]])
    assert "inside the frame" in det.check_homography(far, 0, 100, 120, 640, 360)[1]
    tiny = np.diag([0.01, 0.01, 1.0])  # the runway shrunk to a few pixels
    assert "covers" in det.check_homography(tiny, 0, 100, 120, 640, 360)[1]


def test_implausible_area_rejected() -> None:
    f = render(TARGETS[0], seed=0)
    res = RoiDetector(reference_bank(), RoiConfig(min_area_frac=0.5)).detect(f.image)
    assert res.roi is None and "covers" in res.reason


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="method must be one of"):
        RoiConfig(method="prosac")
    with pytest.raises(ValueError, match="ratio"):
        RoiConfig(ratio=1.5)


@pytest.mark.parametrize("detector", ["surf", "orb"])
def test_matching_is_bfmatcher_knn_with_the_ratio_test(detector: str) -> None:
    # _match takes the two nearest neighbours from cv2.batchDistance (BFMatcher's kernel)
    # without DMatch objects: the same matches as knnMatch and the ratio test on DMatch.distance.
    from vision.references import detect_features

    bank = reference_bank(detector=detector)
    det = RoiDetector(bank)
    kp, desc = detect_features(bank.detector, render(TARGETS[1], seed=0).image, bank.work_scale)
    matcher = bank.detector.matcher()
    for ref in bank.references:
        knn = matcher.knnMatch(desc, ref.descriptors, k=2)
        pairs = [(m[0].queryIdx, m[0].trainIdx) for m in knn if len(m) == 2 and m[0].distance < 0.75 * m[1].distance]
        src, dst = det._match(desc, kp, ref.descriptors, ref.points)
        q, t = np.array(pairs).T
        np.testing.assert_array_equal(src.reshape(-1, 2), ref.points[t])
        np.testing.assert_array_equal(dst.reshape(-1, 2), kp[q, :2])


def test_fit_iterations_follow_the_least_acceptable_inlier_fraction() -> None:
    det = RoiDetector(reference_bank(), RoiConfig(ransac_iters=2000, confidence=0.995))
    assert det._iterations(10, 15) == 1  # more inliers needed than matches: hopeless, one try
    # 40 matches, 15 needed: an inlier fraction of 0.375 gives an all-inlier sample of 4 with
    # probability 0.0198; 0.995 confidence needs 266 draws
    assert det._iterations(40, 15) == 266
    assert det._iterations(400, 15) == 1354  # the acceptance ratio 0.25 rules
    assert RoiDetector(reference_bank(), RoiConfig(ransac_iters=500))._iterations(400, 15) == 500


@pytest.mark.parametrize("method", ["usac", "ransac"])
def test_detection_is_deterministic_and_methods_agree(method: str) -> None:
    f = render(TARGETS[1], seed=0)
    a = RoiDetector(reference_bank(), RoiConfig(method=method)).detect(f.image)
    b = RoiDetector(reference_bank(), RoiConfig(method=method)).detect(f.image)
    assert a.roi is not None and b.roi is not None
    assert a.roi.polygon.tobytes() == b.roi.polygon.tobytes() and a.inliers == b.inliers
    c = RoiDetector(reference_bank(), RoiConfig(method="usac" if method == "ransac" else "ransac")).detect(f.image)
    assert polygon_iou(a.roi.polygon, c.roi.polygon) > 0.95
    # references with fewer matches than the winner's inliers are not fitted (-1): they cannot win
    fitted = [i for i, n in enumerate(a.inliers) if n >= 0]
    assert all(a.matches[i] <= a.roi.inliers for i, n in enumerate(a.inliers) if n < 0 and a.matches[i] >= 15)
    assert a.roi.reference in fitted


def test_every_fit_failing_is_not_reported_as_too_few_matches() -> None:
    # Plenty of ratio-test matches, but all on one line: no homography can be fitted to them.
    det = RoiDetector(reference_bank())
    t = np.linspace(0, 200, 60)
    pts = np.stack([100 + t, 50 + 0.5 * t], axis=1).reshape(-1, 1, 2).astype(np.float32)
    det._match = lambda *a: (pts, pts + np.float32(2.0))  # the real fit on degenerate input
    res = det.detect(render(TARGETS[0], seed=0).image)
    assert res.roi is None
    assert res.reason.startswith("every homography fit failed"), res.reason
    assert "best 60 matches" in res.reason


def _nose_view(image: np.ndarray, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """``image`` in thick haze (the world at 12 % of its contrast) seen over a textured nose fixed in
    the camera (the same pixels in every image), and the view mask (0 on the nose)."""
    h, w = image.shape[:2]
    vv, uu = np.mgrid[0:h, 0:w]
    nose = ((uu - w / 2) / (0.45 * w)) ** 2 + ((vv - 1.25 * h) / (0.55 * h)) ** 2 < 1.0
    rng = np.random.default_rng(seed)
    blotches = np.kron(rng.integers(40, 220, (h // 6 + 1, w // 6 + 1)), np.ones((6, 6)))[:h, :w]
    hazed = 0.12 * image.astype(np.float64) + 0.88 * 190.0
    out = np.where(nose[..., None], blotches[..., None], hazed)
    return out.round().astype(np.uint8), np.where(nose, 0, 255).astype(np.uint8)


def test_view_mask_keeps_the_homography_off_the_airframe() -> None:
    """In haze the fixed nose's features outnumber the world's and match between any reference and
    any frame with no displacement: the RoI lands where the reference had the runway. With the
    bank's view mask the nose has no features, in the references or in the frame."""
    from vision_synth import reference_frames

    from vision.references import ReferenceBank

    refs = reference_frames(n=6)
    images, mask = zip(*(_nose_view(f.image) for f in refs), strict=True)
    polys = [f.polygon for f in refs]
    target = Approach(distance_m=900, lateral_m=20, yaw_deg=4.0, glide_deg=5.0)
    f = render(target, seed=0)
    frame, _ = _nose_view(f.image)
    plain = RoiDetector(ReferenceBank.build(list(images), polys, work_scale=1.0, contrast="clahe")).detect(frame)
    masked_bank = ReferenceBank.build(list(images), polys, work_scale=1.0, contrast="clahe", mask=mask[0])
    masked = RoiDetector(masked_bank).detect(frame)
    assert plain.roi is not None and polygon_iou(plain.roi.polygon, f.polygon) < 0.3  # carried by the nose
    assert masked.roi is not None, masked.reason
    assert polygon_iou(masked.roi.polygon, f.polygon) > 0.7


# ------------------------------------------------------------------ keyframes


@pytest.fixture(scope="module")
def blind_bank():
    return vision_synth.blind_bank()


KF_FROM = Approach(distance_m=600, lateral_m=8, yaw_deg=1.0, glide_deg=5.0)
KF_TO = Approach(distance_m=560, lateral_m=7, yaw_deg=1.2, glide_deg=5.0, roll_deg=1.0)  # ten frames on


def _roi_of(polygon: np.ndarray, reference: int = 0, keyframe: int = 0) -> Roi:
    x0, y0 = np.floor(polygon.min(axis=0)).astype(int)
    x1, y1 = np.ceil(polygon.max(axis=0)).astype(int)
    return Roi(polygon, (int(x0), int(y0), int(x1 - x0), int(y1 - y0)), reference, 40, np.eye(3), keyframe)


def test_a_keyframe_finds_the_runway_the_bank_does_not(blind_bank) -> None:
    a, b = render(KF_FROM, seed=0), render(KF_TO, seed=0)
    det = RoiDetector(blind_bank, RoiConfig(keyframe=True))
    assert det.detect(a.image).roi is None  # the bank is blind
    kf = det.keyframe(_roi_of(a.polygon))
    assert kf is not None and kf.links == 0 and len(kf.points) >= RoiConfig().min_inliers
    # only features about the runway (its polygon grown by a quarter of its size each way), no sky
    assert kf.points[:, 1].min() > a.polygon[:, 1].min() - 0.5 * np.ptp(a.polygon[:, 1]) - 1
    res = det.detect(b.image, kf)
    assert res.roi is not None, res.reason
    assert polygon_iou(res.roi.polygon, b.polygon) > 0.9
    assert res.roi.keyframe == 1 and res.roi.reference == 0
    assert "keyframe (link 1 from reference 0)" in res.reason and "bank:" in res.reason
    assert "keyframe" in res.timings_ms
    # a keyframe made from that RoI carries the chain on
    assert det.keyframe(res.roi).links == 1


def test_a_keyframe_is_matched_only_when_asked_and_within_its_links(blind_bank) -> None:
    a, b = render(KF_FROM, seed=0), render(KF_TO, seed=0)
    off = RoiDetector(blind_bank, RoiConfig())
    off.detect(a.image)
    kf = off.keyframe(_roi_of(a.polygon))
    assert off.detect(b.image, kf).roi is None  # RoiConfig.keyframe off: the bank alone
    on = RoiDetector(blind_bank, RoiConfig(keyframe=True, keyframe_max_links=3))
    spent = replace(kf, links=3)
    res = on.detect(b.image, spent)
    assert res.roi is None and "keyframe" not in res.reason
    assert on.detect(b.image, replace(kf, links=2)).roi.keyframe == 3


def test_the_bank_comes_before_the_keyframe() -> None:
    a, b = render(KF_FROM, seed=0), render(KF_TO, seed=0)
    det = RoiDetector(reference_bank(), RoiConfig(keyframe=True))
    assert det.detect(a.image).roi is not None
    kf = det.keyframe(_roi_of(a.polygon))
    res = det.detect(b.image, kf)
    assert res.roi is not None and res.roi.keyframe == 0 and res.reason == "ok"


def test_a_keyframe_of_a_frame_with_nothing_near_the_runway_is_none(blind_bank) -> None:
    det = RoiDetector(blind_bank, RoiConfig(keyframe=True))
    assert det.keyframe(_roi_of(np.array([[10.0, 20], [20, 20], [20, 10], [10, 10]]))) is None  # no frame yet
    det.detect(np.full((360, 640, 3), 128, np.uint8))
    assert det.keyframe(_roi_of(np.array([[200.0, 300], [440, 300], [360, 120], [280, 120]]))) is None


def test_keyframe_config_errors() -> None:
    with pytest.raises(ValueError, match="keyframe_max_links"):
        RoiConfig(keyframe_max_links=0)
    with pytest.raises(ValueError, match="keyframe_margin_frac"):
        RoiConfig(keyframe_margin_frac=-0.1)
