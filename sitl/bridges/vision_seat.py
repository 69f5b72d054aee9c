"""The vision module in the companion's seat of a lockstep run.

The hall renders the camera (sitl/bridges/frames.py) and hands each frame, as a BGR array, to the same
``vision.onboard.OnboardComputer`` that `runway-sitl onboard` runs as its own process. It talks to
the autopilot over the in-memory MAVLink pipe: telemetry in, decision out (MAV_CMD_DO_GO_AROUND on
ABORT, MAV_CMD_NAV_LAND to confirm a landing). Nothing here short-cuts the protocol.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from autopilot_stub.state import AircraftState
from scenes.truth import RunwayTruth
from scenes.types import Frame
from sitl.bridges import scenes as bridge
from sitl.bridges.frames import FrameRecorder
from sitl.config import paths
from sitl.errors import InputError
from sitl.world.model import scenario_relative
from sitl.world.setup import Prepared
from vision.decision import DecisionConfig
from vision.edges import EdgeConfig
from vision.layout import RunwayLayout
from vision.onboard import OnboardComputer
from vision.pipeline import PipelineConfig, VisionPipeline, roi_from_polygon
from vision.roi import RoiConfig
from vision.tracker import TrackerConfig
from vision.types import Intrinsics, Roi

CACHE_DIR = paths.cache_dir("references")


def vision_intrinsics(prep: Prepared) -> Intrinsics:
    """What the onboard computer knows of its camera: the same lens model the renderer uses."""
    cam = bridge.intrinsics_for(prep.scenario.camera)
    return Intrinsics(cam.K, cam.dist_coeffs, cam.width, cam.height, cam.model)


def sf_model_file(prep: Prepared) -> str | None:
    """The scenario's ``vision.sf_model``, resolved beside the scenario file; None: the shipped model."""
    name = prep.scenario.vision.sf_model
    return None if name is None else str(scenario_relative(name, prep.source))


def pipeline_config(prep: Prepared) -> PipelineConfig:
    sc = prep.scenario
    v = sc.vision
    # The feature detector is the reference bank's (built for sc.vision.detector).
    cfg = PipelineConfig(
        roi=RoiConfig(lights=v.lights, keyframe=v.keyframes),
        tracker=replace(TrackerConfig(), redetect_every=v.redetect_every),
        edges=EdgeConfig(method=v.edges, model_path=sf_model_file(prep), sf_trees=v.sf_trees,
                         max_upscale=v.edge_max_upscale, sf_blur_sigma=v.sf_blur_sigma,
                         sf_noise_gate=v.sf_noise_gate, sf_snap_px=v.sf_snap_px),
        mount_pitch_deg=-sc.camera.pitch_deg,
        runway_width_m=prep.world.runway.width_m,
        # a distorted lens: lines fitted in the undistorted image (Detection.undistorted), which the
        # scoring judges against the truth drawn there (RunwayTruth.<seg>_und_px)
        undistort_edges=v.undistort_edges,
    )
    return cfg


def decision_config(prep: Prepared) -> DecisionConfig:
    d = prep.scenario.vision.decision
    return DecisionConfig(
        decision_height_m=prep.scenario.approach.decision_height_m,
        window_frames=d.window_frames,
        min_found_fraction=d.min_found_fraction,
        min_confidence=d.min_confidence,
        max_lateral_offset_m=d.max_lateral_offset_m,
        max_heading_error_deg=d.max_heading_error_deg,
    )


def truth_roi(truth: RunwayTruth, width: int, height: int) -> Roi | None:
    """The runway RoI a perfect homography would give: the true sidelines (clipped to the image)
    as the polygon near-left, near-right, far-right, far-left; None when a sideline is not in view."""
    left, right = truth.left_sideline_px, truth.right_sideline_px
    if left is None or right is None:
        return None
    poly = np.array([left[0], right[0], right[1], left[1]], np.float64)
    try:
        return roi_from_polygon(poly, width, height)
    except ValueError:  # degenerate or outside the frame: let the pipeline search
        return None


class VisionSeat:
    """Frames from the recorder -> OnboardComputer; its MAVLink on the companion end of the pipe."""

    def __init__(self, prep: Prepared, recorder: FrameRecorder, transport, clock, bank=None,
                 overlay_path: Path | None = None) -> None:
        from sitl.bridges.references import build_reference_bank

        sc = prep.scenario
        self.prep = prep
        self.bank = bank if bank is not None else build_reference_bank(
            prep, count=sc.vision.references, detector=sc.vision.detector, cache_dir=CACHE_DIR,
            renderer=recorder.renderer)
        self.pipeline = VisionPipeline(pipeline_config(prep), self.bank, vision_intrinsics(prep))
        try:  # the runway's threshold and neighbours, for the decision's wrong-runway check
            layout = RunwayLayout.from_meta(self.bank.meta, "reference bank meta")
        except ValueError as exc:
            raise InputError(sc.name, "references", str(exc)) from None
        # The camera starts at vision.start_distance_m: before its first frame there is no video to lose.
        self.onboard = OnboardComputer(transport, self.pipeline, decision_config(prep), clock=clock,
                                       lost_video_from="first_frame",
                                       redetect_after_decision_every=sc.vision.redetect_after_decision_every,
                                       layout=layout)
        self.recorder = recorder
        self.roi_from_truth = sc.vision.roi_source == "truth"
        self.truths: list[RunwayTruth] = []
        self.frame_times: list[float] = []
        self._frame_of: dict[int, int] = {}  # id(detection) -> camera frame index
        self._dets_with_frames: list = []
        self.overlay_path = overlay_path
        self._overlay = None  # an Mp4Writer, opened on the first frame the module sees
        self.stills: dict[str, np.ndarray] = {}  # overlay frames for the report: "first", "decision", "last"
        recorder.add_listener(self.on_frame)

    def on_frame(self, time_s: float, frame: Frame, truth: RunwayTruth, state: AircraftState) -> None:
        roi = truth_roi(truth, frame.rgb.shape[1], frame.rgb.shape[0]) if self.roi_from_truth else None
        bgr = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
        det = self.onboard.on_frame(bgr, time_s, roi)
        if det is not None and (self.overlay_path is not None or "first" not in self.stills
                                or ("decision" not in self.stills and self.onboard.decision is not None)):
            self._draw(bgr, det, time_s)
        if det is not None:
            self._frame_of[id(det)] = self.recorder.count - 1
            self._dets_with_frames.append(det)
            self.truths.append(truth)
            self.frame_times.append(time_s)

    def _draw(self, bgr: np.ndarray, det, time_s: float) -> None:  # noqa: ANN001 - a vision Detection
        """The paper's Figure 4 on the frame: into the overlay video, and kept as stills for the report."""
        from vision.overlay import draw_overlay

        shown = draw_overlay(bgr, det, intrinsics=self.pipeline.intrinsics)
        rgb = np.ascontiguousarray(shown[..., ::-1])
        if "first" not in self.stills:
            self.stills["first"] = rgb
        if self.onboard.decision is not None and "decision" not in self.stills:
            self.stills["decision"] = rgb
        self.stills["last"] = rgb
        if self.overlay_path is not None:
            if self._overlay is None:
                from sitl.bridges.video import Mp4Writer

                h, w = rgb.shape[:2]
                self._overlay = Mp4Writer(self.overlay_path, w - w % 2, h - h % 2, self.prep.scenario.camera.fps)
            self._overlay.write(rgb[: rgb.shape[0] - rgb.shape[0] % 2, : rgb.shape[1] - rgb.shape[1] % 2], time_s)

    def close(self) -> Path | None:
        """Finish the overlay video; its path, or None when none was written."""
        if self._overlay is None:
            return None
        return self._overlay.close()

    def abort(self) -> None:
        if self._overlay is not None:
            self._overlay.abort()

    def update(self, time_s: float) -> None:
        self.onboard.update(time_s)

    def onboard_times(self) -> list[float | None]:
        """The simulated time of each of the onboard computer's detections (None when coasting
        without a frame)."""
        times = dict(zip((id(d) for d in self._dets_with_frames), self.frame_times, strict=True))
        return [times.get(id(d)) for d in self.onboard.detections]

    def detection_columns(self) -> dict[str, list]:
        """The detections table, each row with the camera ``frame`` it came from (None for the
        steps the pipeline coasted without a frame); columns are the union over all rows."""
        rows = []
        for det in self.onboard.detections:
            rec = dict(det.as_record())
            rec["frame"] = self._frame_of.get(id(det))
            rows.append(rec)
        keys: list[str] = []
        for r in rows:
            keys.extend(k for k in r if k not in keys)
        return {k: [r.get(k) for r in rows] for k in keys}

    def summary(self) -> dict:
        s = self.onboard.summary()
        s["frames_processed"] = len(self.frame_times)
        return s


def camera_gate(world, start_distance_m: float, hook):
    """A frame hook that renders only once the aircraft is within ``start_distance_m`` of the
    threshold (the vision module has nothing to see further out, and rendering costs)."""

    def gated(time_s: float, state: AircraftState) -> None:
        along = float(world.geodetic_to_runway(state.lat_deg, state.lon_deg, state.alt_msl_m)[0])
        if -along <= start_distance_m or math.isnan(along):
            hook(time_s, state)

    return gated
