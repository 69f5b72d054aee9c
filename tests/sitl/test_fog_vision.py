"""The vision module on the scene renderer's 1.2 km fog (Koschmieder), at EGFD 05 on the paper's 6 deg
approach: what each fog measure of the RoI and edge stages buys, on frames where the runway is in
plain view (600-800 m, transmission 10-14 %).

- Edges: with the true RoI, the low-contrast stretch (EdgeConfig.min_span) is what lets the forest
  find the sidelines; without it the crop yields no Hough line at all.
- RoI: SURF's threshold floor (min_hessian_threshold) fills the keypoint budget of the fogged
  references and frames; without it they hold a few dozen keypoints and no homography is accepted.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from scenes.truth import runway_truth
from sitl.bridges import scenes as bridge
from sitl.bridges.references import condition_weather, reference_views, render_references, work_scale_for
from sitl.bridges.renderer import shared_renderer
from sitl.bridges.vision_seat import pipeline_config, truth_roi, vision_intrinsics
from sitl.world.setup import prepare
from vision.pipeline import VisionPipeline
from vision.references import DEFAULT_PARAMS, ReferenceBank
from vision.roi import RoiDetector
from vision.types import Telemetry

pytestmark = pytest.mark.slow

PITCH_DEG = -3.5


@pytest.fixture(scope="module")
def fog():
    prep = prepare("paper-base", {"runway": "05", "airport": "EGFD", "weather.visibility_m": 1200.0,
                                  "vision.contrast": "clahe"})
    sc, world = prep.scenario, prep.world
    airport = bridge.airport_for(world, sc.seed, sc.weather.runway_surface, scene=sc.scene, source=prep.source)
    intr = bridge.intrinsics_for(sc.camera)
    weather = bridge.weather_for(sc.weather, sc.seed)
    frames = {}
    for d in (800, 600):
        h = (d + sc.approach.aim_point_m) * math.tan(math.radians(sc.approach.glideslope_deg))
        state = bridge.state_at(world, -d, 0.0, h, pitch_deg=PITCH_DEG, speed_m_s=22.0)
        model = bridge.camera_model_for(sc.camera, state)
        pose = bridge.pose_for(world, state, sc.camera)
        frame = shared_renderer().draw(airport, pose, intr, weather, model, seed=sc.seed)
        truth = runway_truth(airport.runway, pose, intr, model, terrain=airport.terrain)
        frames[d] = (np.ascontiguousarray(frame.rgb[..., ::-1]), truth, h)
    return prep, frames


def _sides(prep, frame, truth, height, **edges) -> set[str]:
    cfg = pipeline_config(prep)
    cfg = replace(cfg, edges=replace(cfg.edges, **edges))
    pipe = VisionPipeline(cfg, None, vision_intrinsics(prep))
    roi = truth_roi(truth, frame.shape[1], frame.shape[0])
    seen = set()
    for _ in range(3):
        d = pipe.process(frame, Telemetry(0.0, PITCH_DEG, height), roi=roi)
        seen |= {s for s, m in (("left", d.measured_left), ("right", d.measured_right)) if m is not None}
    return seen


@pytest.mark.parametrize("distance", [800, 600])
def test_fogged_sidelines_need_the_contrast_stretch(fog, distance) -> None:
    prep, frames = fog
    frame, truth, h = frames[distance]
    assert _sides(prep, frame, truth, h) == {"left", "right"}
    assert _sides(prep, frame, truth, h, min_span=0.0) == set()


def test_fogged_runway_is_matched_only_with_the_threshold_floor(fog) -> None:
    prep, frames = fog
    sc, world = prep.scenario, prep.world
    w = condition_weather(sc, "fog")
    views = [v for v in reference_views(sc, 12) if -v.along_m <= w.visibility_m]
    images, polygons = render_references(world, sc, views, shared_renderer(), w, prep.source)
    frame = frames[800][0]
    found = {}
    for floor in (None, DEFAULT_PARAMS["surf"]["min_hessian_threshold"]):
        params = {"min_hessian_threshold": floor}
        bank = ReferenceBank.build(images, polygons, params=params, work_scale=work_scale_for(sc.camera.width_px),
                                   contrast="clahe")
        counts = [len(r.keypoints) for r in bank.references]
        res = RoiDetector(bank).detect(frame)
        found[floor] = (min(counts), res.n_keypoints, res.roi is not None)
    assert found[None][0] < 100 and found[None][1] < 100 and not found[None][2], found
    floored = found[DEFAULT_PARAMS["surf"]["min_hessian_threshold"]]
    assert floored[0] > 200 and floored[1] > 300 and floored[2], found
