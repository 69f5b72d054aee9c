"""The whole pipeline on a synthetic approach: statuses, lines, offset and heading, bad frames."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from vision_synth import Approach, blind_bank, reference_bank, render, up_vector

from vision.edges import EdgeConfig, crop_roi, line_to_crop
from vision.geometry import body_forward_in_camera, estimate_runway, polygon_iou
from vision.pipeline import PipelineConfig, VisionPipeline, validate_frame
from vision.tracker import TrackerConfig
from vision.types import FrameError, Intrinsics, Status, Telemetry

INTR = Intrinsics.from_fov(640, 360, 60.0)


def approach(k: int) -> Approach:
    return Approach(distance_m=1000 - 25 * k, lateral_m=12 - 0.2 * k, yaw_deg=1.5, glide_deg=5.5)


@pytest.fixture(scope="module")
def frames():
    return [render(approach(k)) for k in range(14)]


def test_offset_and_heading_from_exact_sidelines() -> None:
    """Geometry alone: exact lines -> offset within 1% and heading within 0.05 deg."""
    for a in (Approach(distance_m=800, lateral_m=12, yaw_deg=2), Approach(distance_m=400, lateral_m=-8,
              yaw_deg=-3, roll_deg=5, mount_pitch_deg=3, pitch_deg=-1)):
        f = render(a)
        est = estimate_runway(f.left, f.right, f.intrinsics, up_vector(a), height_m=a.height_m,
                              forward_cam=body_forward_in_camera(a.mount_pitch_deg))
        assert est.lateral_offset_m == pytest.approx(a.lateral_m, rel=0.01)
        assert est.heading_error_deg == pytest.approx(a.yaw_deg, abs=0.05)
        assert est.runway_width_m == pytest.approx(a.width_m, rel=0.01)
        by_width = estimate_runway(f.left, f.right, f.intrinsics, up_vector(a), runway_width_m=a.width_m)
        assert by_width.height_m == pytest.approx(a.height_m, rel=0.01)
        assert estimate_runway(f.right, f.left, f.intrinsics, up_vector(a), height_m=a.height_m) is None  # swapped


def test_approach_sequence(frames) -> None:
    pipe = VisionPipeline(PipelineConfig(tracker=TrackerConfig(redetect_every=5)), reference_bank(), INTR)
    dets = [pipe.process(f.image, f.telemetry) for f in frames]
    statuses = [d.status for d in dets]
    assert statuses[0] is Status.DETECTING and statuses[1] is Status.TRACKING
    assert [i for i, s in enumerate(statuses) if s is Status.DETECTING] == [0, 6, 12]  # every 5 tracked frames
    for d, f in zip(dets, frames, strict=True):
        assert d.left is not None and d.right is not None and d.confidence > 0.5
        v = d.roi.polygon[:, 1].mean()
        assert abs(d.left.line.u_at(v) - f.left.u_at(v)) < 3 and abs(d.right.line.u_at(v) - f.right.u_at(v)) < 3
        a = f.approach
        assert d.lateral_offset_m == pytest.approx(a.lateral_m, rel=0.10)  # within 10%
        assert d.heading_error_deg == pytest.approx(a.yaw_deg, abs=0.5)
        assert d.centreline is not None and d.centreline.segment is not None
        assert {"edges", "lines", "kalman", "geometry", "total"} <= set(d.timings_ms)
        assert ("detect" in d.timings_ms) == (d.status is Status.DETECTING)
    rec = dets[3].as_record()
    assert rec["status"] == "tracking" and rec["left_r_px"] == dets[3].left.line.r


def test_offset_scaled_by_runway_width_without_height(frames) -> None:
    # Scaling by the width needs the width in pixels: at 800 m the runway is ~30 px wide at
    # 640x360 and each detected edge sits ~0.5-1 px inside its painted side stripe, so 10% holds
    # from here on in (further out it is ~15%).
    cfg = PipelineConfig(runway_width_m=45.0)
    pipe = VisionPipeline(cfg, reference_bank(), INTR)
    for f in frames[8:12]:
        t = f.telemetry
        d = pipe.process(f.image, Telemetry(t.roll_deg, t.pitch_deg, None))
    assert d.lateral_offset_m == pytest.approx(f.approach.lateral_m, rel=0.10)
    # neither height nor width: no metric offset, but lines still reported
    pipe2 = VisionPipeline(PipelineConfig(), reference_bank(), INTR)
    d2 = pipe2.process(frames[0].image, Telemetry(0.0, -5.5, None))
    assert d2.lateral_offset_m is None and d2.left is not None


def test_bad_frames_counted_then_coast_then_lost(frames) -> None:
    pipe = VisionPipeline(PipelineConfig(coast_frames=4), reference_bank(), INTR)
    for f in frames[:3]:
        good = pipe.process(f.image, f.telemetry)
    assert good.found
    bad_inputs = [None, np.zeros((360, 640, 3), np.float32), np.zeros((720, 1280, 3), np.uint8)]
    outs = [pipe.process(b) for b in bad_inputs]
    assert [o.status for o in outs] == [Status.COASTING] * 3
    assert [o.bad_frames for o in outs] == [1, 2, 3] and pipe.bad_frames == 3
    assert "None" in outs[0].note and "float32" in outs[1].note and "1280x720" in outs[2].note
    assert outs[0].left is not None and outs[0].confidence < good.confidence  # the prediction, less sure
    assert outs[2].confidence < outs[0].confidence
    lost = pipe.process(None)
    assert lost.status is Status.LOST and lost.confidence == 0 and lost.left is None and lost.bad_frames == 4
    again = pipe.process(frames[3].image, frames[3].telemetry)  # recovers by re-detection
    assert again.status is Status.DETECTING and again.bad_frames == 4


def test_no_runway_is_lost_not_an_error() -> None:
    pipe = VisionPipeline(PipelineConfig(), reference_bank(), INTR)
    d = pipe.process(np.full((360, 640, 3), 180, np.uint8))
    assert d.status is Status.LOST and "runway not found" in d.note


def test_validate_frame_messages_and_strict_mode() -> None:
    with pytest.raises(FrameError, match="None"):
        validate_frame(None, INTR)
    with pytest.raises(FrameError, match="uint8, got dtype float64"):
        validate_frame(np.zeros((360, 640, 3)), INTR)
    with pytest.raises(FrameError, match=r"shape \(360, 640, 4\)"):
        validate_frame(np.zeros((360, 640, 4), np.uint8), INTR)
    with pytest.raises(FrameError, match="numpy array, got list"):
        validate_frame([[0]], INTR)
    assert validate_frame(np.zeros((360, 640), np.uint8), INTR).shape == (360, 640, 3)
    pipe = VisionPipeline(PipelineConfig(strict_frames=True), reference_bank(), INTR)
    with pytest.raises(FrameError, match="intrinsics are for 640x360"):
        pipe.process(np.zeros((10, 10, 3), np.uint8))


def test_vision_imports_no_other_room() -> None:
    code = ("import sys, vision.pipeline, vision.io, vision.overlay, vision.decision; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('sitl', 'scenes', 'autopilot_stub')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="scale_source"):
        PipelineConfig(scale_source="gps")
    with pytest.raises(ValueError, match="runway_width_m"):
        PipelineConfig(runway_width_m=0.0)
    assert math.isfinite(PipelineConfig().coast_decay)
    with pytest.raises(ValueError, match="anchor_min_overlap"):
        PipelineConfig(anchor_min_overlap=1.5)


def _drifted_off(frames, overlap: float):
    """Track three frames, then put the tracker's box beside the runway (as a turn pad carries
    it) and process the next frame."""
    from vision.geometry import polygon_bbox
    from vision.types import Roi

    pipe = VisionPipeline(PipelineConfig(tracker=TrackerConfig(redetect_every=50), anchor_min_overlap=overlap),
                          reference_bank(), INTR)
    for f in frames[:4]:
        pipe.process(f.image, f.telemetry)
    poly = frames[4].polygon
    span = poly[:, 0].max() - poly[:, 0].min()
    off = poly + [0.8 * span, 0.0]
    pipe.tracker.reanchor(frames[3].image, Roi(off, polygon_bbox(off, 640, 360)))
    return pipe.process(frames[4].image, frames[4].telemetry), frames[4]


def test_a_tracker_drifted_off_the_runway_is_re_seated_on_the_predicted_runway(frames) -> None:
    det, f = _drifted_off(frames, 0.6)
    assert det.status is Status.TRACKING and det.left is not None and det.right is not None
    xs = det.roi.polygon[:, 0]
    truth = f.polygon[:, 0]
    # the RoI spans the runway again (within a few px of its true extent)
    assert abs(xs.min() - truth.min()) < 6 and abs(xs.max() - truth.max()) < 6, (xs, truth)
    v = det.roi.polygon[:, 1].mean()
    assert abs(det.left.line.u_at(v) - f.left.u_at(v)) < 3
    # without the check the box stays beside the runway and the left side goes unmeasured
    stuck, _ = _drifted_off(frames, 0.0)
    assert stuck.roi.polygon[:, 0].min() > truth.min() + 0.5 * (truth.max() - truth.min())
    assert stuck.measured_left is None


@pytest.mark.parametrize("every", [1, 3])
def test_lost_runway_re_detected_every_k_frames_after_coast_frames_failures(frames, every: int) -> None:
    # Out of the bank's reach (or out of view) every failed re-detection costs a full feature
    # detection; with lost_redetect_every > 1 the pipeline retries every k-th frame once
    # coast_frames re-detections in a row have failed, and re-detects every frame again once found.
    from vision.roi import RoiResult

    pipe = VisionPipeline(PipelineConfig(coast_frames=3, lost_redetect_every=every), reference_bank(), INTR)
    real_detect = pipe.detector.detect
    calls: list[int] = []
    found_from = 12

    def detect(img):
        calls.append(len(seen))
        return real_detect(img) if len(seen) > found_from else RoiResult(None, "forced miss", (), (), 0, {})

    pipe.detector.detect = detect
    seen: list = []
    for _ in range(16):
        seen.append(pipe.process(frames[0].image, frames[0].telemetry))
    if every == 1:
        assert calls == list(range(14))  # every frame until found at frame 13, tracking from then on
    else:
        # 3 misses, then every third frame: found at frame 14 instead of 13
        assert calls == [0, 1, 2, 5, 8, 11, 14]
        assert "re-detecting every 3 frames" in seen[3].note and seen[3].status is Status.LOST
    assert seen[-1].status in (Status.DETECTING, Status.TRACKING)
    with pytest.raises(ValueError, match="lost_redetect_every"):
        PipelineConfig(lost_redetect_every=0)


class _Quiet:
    """A MAVLink transport with no peer, for the onboard module without an autopilot."""

    def send(self, data: bytes) -> None:
        pass

    def receive(self) -> list[bytes]:
        return []


def test_onboard_decision_raises_the_lost_back_off(frames) -> None:
    """Once the onboard module has decided, a lost runway is re-detected on every
    ``redetect_after_decision_every``-th frame only: before, on every frame."""
    from vision.decision import Action, Decision
    from vision.onboard import OnboardComputer
    from vision.roi import RoiResult

    pipe = VisionPipeline(PipelineConfig(coast_frames=3), reference_bank(), INTR)
    calls: list[int] = []
    pipe.detector.detect = lambda img: calls.append(1) or RoiResult(None, "forced miss", (), (), 0, {})
    onboard = OnboardComputer(_Quiet(), pipe, clock=lambda: 0.0, process_before_landing=True,
                              redetect_after_decision_every=5)
    for _ in range(10):
        onboard.on_frame(frames[0].image, 0.0)
    assert len(calls) == 10 and pipe.lost_redetect_every == 1
    onboard._decided(Decision(Action.ABORT, ("runway not found",), 10, 30.0, 0.0, 0.0, None, None), 0.0)
    assert pipe.lost_redetect_every == 5 and pipe.lost_backoff_after == 1
    for _ in range(20):
        onboard.on_frame(frames[0].image, 0.0)
    assert len(calls) == 10 + 4  # every fifth frame
    with pytest.raises(ValueError, match="redetect_after_decision_every"):
        OnboardComputer(_Quiet(), pipe, redetect_after_decision_every=0)


def test_after_the_decision_a_lost_runway_backs_off_from_the_first_failure(frames) -> None:
    """Decided while tracking, then the runway is gone: one full re-detection, then every
    ``redetect_after_decision_every``-th frame (not ``coast_frames`` full-rate attempts first)."""
    from vision.decision import Action, Decision
    from vision.onboard import OnboardComputer
    from vision.roi import RoiResult

    pipe = VisionPipeline(PipelineConfig(coast_frames=15), reference_bank(), INTR)
    onboard = OnboardComputer(_Quiet(), pipe, clock=lambda: 0.0, process_before_landing=True,
                              redetect_after_decision_every=5)
    for f in frames[:3]:
        det = onboard.on_frame(f.image, 0.0)
    assert det is not None and det.found and pipe.tracker.active
    onboard._decided(Decision(Action.LAND, ("all criteria met",), 3, 30.0, 1.0, 0.8, 0.0, 0.0), 0.0)
    calls: list[int] = []
    pipe.detector.detect = lambda img: calls.append(1) or RoiResult(None, "forced miss", (), (), 0, {})
    blank = np.full_like(frames[0].image, 120)
    for _ in range(21):
        onboard.on_frame(blank, 0.0)
    assert 4 <= len(calls) <= 6, len(calls)  # not 15 in a row


def test_a_re_detected_polygon_above_the_horizon_is_refused(frames) -> None:
    """The runway lies on the ground: with the attitude the RoI's corners must lie below the horizon."""
    f = frames[0]
    ok = VisionPipeline(PipelineConfig(), reference_bank(), INTR).process(f.image, f.telemetry)
    assert ok.status is Status.DETECTING
    # the same view with the attitude saying the nose is 15 deg higher: the horizon then runs below
    # the runway's far end in the image, which no runway on the ground can do
    t = f.telemetry
    lifted = Telemetry(t.roll_deg, t.pitch_deg + 15.0, t.height_above_runway_m)
    refused = VisionPipeline(PipelineConfig(), reference_bank(), INTR).process(f.image, lifted)
    assert refused.status is not Status.DETECTING and refused.roi is None
    assert "above the horizon" in refused.note
    unchecked = VisionPipeline(PipelineConfig(max_roi_elevation_deg=None), reference_bank(), INTR)
    assert unchecked.process(f.image, lifted).status is Status.DETECTING
    # without telemetry there is no horizon to check against
    assert VisionPipeline(PipelineConfig(), reference_bank(), INTR).process(f.image).status is Status.DETECTING
    with pytest.raises(ValueError, match="max_roi_elevation_deg"):
        PipelineConfig(max_roi_elevation_deg=float("nan"))
    # nor with an attitude that is only a placeholder (the onboard module before its first ATTITUDE)
    unknown = Telemetry(t.roll_deg, t.pitch_deg + 15.0, t.height_above_runway_m, attitude_known=False)
    assert VisionPipeline(PipelineConfig(), reference_bank(), INTR).process(f.image, unknown).status is Status.DETECTING


def test_sf_bands_around_the_predicted_sidelines(frames) -> None:
    """``EdgeConfig.sf_band_px``: once both sides are predicted and trusted, the forest runs only near
    the predicted sidelines; on this approach the statuses and the measured lines stay as with the
    whole crop. Before a prediction (and for an untrusted side) the whole crop is used."""
    sf = EdgeConfig(method="sf")
    runs = {}
    for band in (0.0, 8.0):
        cfg = PipelineConfig(tracker=TrackerConfig(redetect_every=5), edges=replace(sf, sf_band_px=band))
        pipe = VisionPipeline(cfg, reference_bank(), INTR)
        runs[band] = (pipe, [pipe.process(f.image, f.telemetry) for f in frames[:8]])
    (_, full), (pipe, banded) = runs[0.0], runs[8.0]
    assert [d.status for d in banded] == [d.status for d in full]
    for a, b in zip(full, banded, strict=True):
        for la, lb in ((a.measured_left, b.measured_left), (a.measured_right, b.measured_right)):
            assert (la is None) == (lb is None)
            if la is not None:
                v = a.roi.polygon[:, 1].mean()
                assert abs(la.u_at(v) - lb.u_at(v)) < 0.5
    crop = crop_roi(frames[7].image, banded[-1].roi, pipe.config.edges)
    pred = (pipe.kalman.left, pipe.kalman.right)
    bands = pipe._bands(crop, pred)
    assert bands is not None and len(bands) == 2
    assert bands[0] == line_to_crop(pred[0], crop)
    assert pipe._bands(crop, (pred[0], None)) is None
    assert runs[0.0][0]._bands(crop, pred) is None  # sf_band_px 0: never
    pipe.kalman.misses[1] = pipe.config.trust_frames + 1  # the right side unmeasured for too long
    assert pipe._bands(crop, pred) is None


def test_a_keyframe_chain_re_detects_where_the_bank_stops_matching() -> None:
    """A bank that matched once and then goes blind (rendered references close in, in fog): with
    keyframes the next re-detections match the frames before, with the first match's quality at most."""
    from vision.roi import RoiConfig

    blind = blind_bank()
    seq = [render(Approach(distance_m=620 - 8 * k, lateral_m=8, yaw_deg=1.0, glide_deg=5.0)) for k in range(13)]
    results = {}
    for keyframes in (False, True):
        cfg = PipelineConfig(roi=RoiConfig(keyframe=keyframes, min_inliers=25), tracker=TrackerConfig(redetect_every=5))
        pipe = VisionPipeline(cfg, reference_bank(), INTR)
        first = pipe.process(seq[0].image)
        assert first.status is Status.DETECTING and first.roi.keyframe == 0
        pipe.detector.bank = blind  # from here on no reference matches
        dets = []
        for f in seq[1:]:
            if keyframes and len(dets) == 9:
                pipe._anchor_quality = 0.55  # a weak first match: the chain may not vouch for more
            dets.append(pipe.process(f.image))
        results[keyframes] = dets
        if keyframes:
            redet = [d for d in dets if d.status is Status.DETECTING]
            assert [d.frame_index for d in redet] == [6, 12], [d.note for d in dets]
            assert [d.roi.keyframe for d in redet] == [1, 2]
            assert all("keyframe (link" in d.note for d in redet)
            assert pipe._roi_quality == pytest.approx(0.55)
            # the bank's first polygon carried on by homographies on ~30 features of a 46 x 40 px
            # runway: its far corners ~4 px off
            for d in redet:
                assert polygon_iou(d.roi.polygon, seq[d.frame_index].polygon) > 0.75
    # without keyframes those re-detections fail and tracking carries on
    assert not any(d.status is Status.DETECTING for d in results[False])
    assert any("re-detection failed" in d.note for d in results[False])



def test_a_tracked_box_gates_the_filter_at_half_the_predicted_width(frames) -> None:
    # A far runway is 20-40 px wide, and the fixed 40 px gate one or two runway widths: a box CSRT
    # slid off the runway onto hands lines a width away to the filter. On tracked frames with both
    # sides trusted the pipeline narrows the gate to half the predicted width on the RoI's near row
    # (KalmanConfig.gate_width_frac, off by default; the filter's own refusal is in test_kalman). A
    # re-detected or supplied RoI is not the tracker's: the fixed gate.
    from vision.kalman import KalmanConfig, SidelineKalman

    seen: dict[object, list] = {}
    real_update = SidelineKalman.update
    for frac in (0.5, None):
        pipe = VisionPipeline(PipelineConfig(tracker=TrackerConfig(redetect_every=50),
                                             kalman=KalmanConfig(gate_width_frac=frac)), reference_bank(), INTR)
        calls: list = []

        def spy(left, right, gate_px=None, _k=pipe.kalman, _calls=calls):
            _calls.append([gate_px, _k.left, _k.right])
            return real_update(_k, left, right, gate_px)

        pipe.kalman.update = spy
        for f in frames[:8]:
            det = pipe.process(f.image, f.telemetry)
            row = det.roi.bbox[1] + det.roi.bbox[3]
            pl, pr = calls[-1][1], calls[-1][2]
            calls[-1][1:] = [det.status, None if pl is None or pr is None else abs(pr.u_at(row) - pl.u_at(row))]
        seen[frac] = calls
    statuses = [c[1] for c in seen[0.5]]
    assert statuses[0] is Status.DETECTING and statuses.count(Status.TRACKING) >= 5
    assert seen[0.5][0][0] is None  # re-detected: the fixed gate
    tracked = [(g, w) for g, st, w in seen[0.5][2:] if st is Status.TRACKING]
    assert tracked and all(w is not None and 15 < w < 70 and g == pytest.approx(max(6.0, 0.5 * w)) for g, w in tracked)
    assert all(g is None for g, _, _ in seen[None])
