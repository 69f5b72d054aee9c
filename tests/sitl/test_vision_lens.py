"""A fisheye camera, frame by frame: rendered frames (scenes), the vision pipeline on the true RoI
(the seat's ``truth_roi``), scored by ``frame_metrics`` against the truth table (``truth_row``).

With the edge points undistorted (the pipeline's default, the seat's ``vision.undistort_edges``)
the sidelines are judged correct against the truth in the undistorted image; fitting straight
lines to the curved sidelines of the camera's own image instead is judged worse against the
truth there. The view: 60 m over the touchdown zone, looking 40 deg down and 15 deg left of the
runway through a 120 deg fisheye, so the right sideline sweeps through the curved part of the view.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from scenes.geometry import approach_pose
from scenes.truth import runway_truth
from scenes.types import Airport, CameraIntrinsics, CameraModel, RunwayGeometry
from sitl.bridges.frames import TRUTH_COLUMNS, truth_row
from sitl.bridges.renderer import shared_renderer
from sitl.bridges.vision_seat import truth_roi
from sitl.evaluation import metrics as m
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.types import Intrinsics

RWY = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)  # EGFD 17
FISHEYE = CameraIntrinsics.from_fov(640, 360, 120.0, model="fisheye")
DISTANCES_M = (-100.0, -130.0, -160.0, -190.0, -220.0)  # past the threshold, on the 6 deg path to 700 m

pytestmark = pytest.mark.slow  # ~30 s of rendering (airport, shaders) on llvmpipe


@pytest.fixture(scope="module")
def frames():
    airport = Airport("EGFD", RWY, seed=1)
    renderer = shared_renderer()
    model = CameraModel(mount="belly")
    out = []
    for i, d in enumerate(DISTANCES_M):
        pose = approach_pose(RWY, d, 6.0, yaw_offset_deg=-15.0, pitch_deg=-40.0, aim_along_m=700.0)
        frame = renderer.draw(airport, pose, FISHEYE, model=model, seed=i)
        out.append((cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR), runway_truth(RWY, pose, FISHEYE, model)))
    return out


def _truth_table(frames) -> dict[str, list]:
    cols: dict[str, list] = {c: [] for c in TRUTH_COLUMNS}
    for i, (_, t) in enumerate(frames):
        row = {"frame": i, "time_s": i / 15, **truth_row(t)}
        for c in TRUTH_COLUMNS:
            cols[c].append(row[c])
    return cols


def _score(frames, undistort: bool) -> dict[str, np.ndarray]:
    intr = Intrinsics(FISHEYE.K, FISHEYE.dist_coeffs, FISHEYE.width, FISHEYE.height, FISHEYE.model)
    rows = []
    for i, (bgr, truth) in enumerate(frames):
        # a fresh pipeline per frame: each frame's lines are its own (no Kalman memory to blur the A/B)
        pipe = VisionPipeline(PipelineConfig(undistort_edges=undistort, runway_width_m=RWY.width_m), None, intr)
        det = pipe.process(bgr, None, truth_roi(truth, FISHEYE.width, FISHEYE.height))
        assert det.undistorted is undistort
        rec = det.as_record()
        rec["frame"] = i
        rows.append(rec)
    dets = {k: [r.get(k) for r in rows] for k in rows[0]}
    return m.frame_metrics(dets, _truth_table(frames), FISHEYE.width, FISHEYE.height)


def test_fisheye_sidelines_are_correct_undistorted_and_worse_fitted_to_the_curves(frames) -> None:
    curved = [float(np.abs(t.right_sideline_und_px - t.right_sideline_px).max()) for _, t in frames]
    assert min(curved) > 20.0  # the lens moves the sideline's ends by tens of pixels: a strong fisheye
    on, off = _score(frames, True), _score(frames, False)
    assert on["undistorted"].all() and not off["undistorted"].any()
    acc_on, acc_off = m.sideline_accuracy(on), m.sideline_accuracy(off)
    assert acc_on is not None and acc_off is not None
    assert acc_on >= 90.0, (acc_on, on["left_max_dist_px"], on["right_max_dist_px"])
    assert acc_off <= acc_on - 30.0, (acc_on, acc_off)
    # the curved sideline: straight lines fitted to its image miss the ends of its chord by far more
    tau = m.Tolerance().pixels(FISHEYE.width, FISHEYE.height)
    assert float(np.nanmedian(off["right_max_dist_px"])) > tau > float(np.nanmedian(on["right_max_dist_px"]))
