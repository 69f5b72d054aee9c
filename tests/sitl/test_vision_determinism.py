"""Lockstep with the camera and the vision module is reproducible: the same scenario and seed give
the same frames, the same detections and the same flight, run after run. Twice in one process, so
nothing may hang on global state (OpenCV's RNG, caches warmed by the first run)."""

from __future__ import annotations

import hashlib

from sitl.sim.closed_loop import fly
from sitl.world.setup import prepare

SETTINGS = {"vision.enabled": True, "camera.width_px": 320, "camera.height_px": 240, "camera.fps": 10.0,
            "approach.start_distance_m": 600.0, "vision.start_distance_m": 600.0}


def _fingerprint(flown) -> tuple:
    frames = hashlib.sha256()
    for f in flown.recorder.frames:
        frames.update(f.rgb.tobytes())
    detections = [{k: v for k, v in d.as_record().items() if not k.startswith("ms_")}
                  for d in flown.seat.onboard.detections]
    r = flown.result.to_dict()
    return frames.hexdigest(), detections, r["outcome"], r["vision"]["decision"], r["touchdown"]


def test_same_scenario_and_seed_same_frames_detections_and_flight(data_dir):
    prep = prepare("flight-only", SETTINGS)
    a = fly(prep, keep_frames=True)
    b = fly(prep, keep_frames=True)
    assert len(a.recorder.frames) > 100 and len(a.seat.onboard.detections) > 100
    fa, fb = _fingerprint(a), _fingerprint(b)
    assert fa[0] == fb[0], "frames differ"
    assert fa[1] == fb[1], "detections differ"
    assert fa[2:] == fb[2:]
    assert any(d["status"] == "detecting" for d in fa[1])  # re-detection ran (feature matching, homography)
