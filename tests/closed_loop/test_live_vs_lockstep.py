"""Live mode against lockstep: the same scenario gives the same decision whether the vision module
sits in the companion's seat of the in-memory pipe or runs as its own process behind RTP video and
MAVLink on UDP. Slow (real time): `make test-slow`."""

from __future__ import annotations

import pytest

from sitl.sim.closed_loop import fly
from sitl.sim.live import run_live
from sitl.world.setup import prepare

CASES = {
    "clear": {},
    "dense-fog": {"weather.visibility_m": 150.0},
}
BASE = {"vision.enabled": True, "camera.width_px": 640, "camera.height_px": 360, "camera.fps": 10.0,
        "approach.start_distance_m": 1200.0, "vision.start_distance_m": 1200.0}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_same_decision_in_lockstep_and_live(case, tmp_path, data_dir):
    prep = prepare("flight-only", BASE | CASES[case])
    lockstep = fly(prep).result.to_dict()["vision"]["decision"]["action"]
    live = run_live(prep, tmp_path / "live", mavlink_port=14700 + len(case), video_port=5700 + 2 * len(case))
    assert live.onboard.get("decision"), live.onboard_log[-2000:]
    assert live.onboard["decision"]["action"] == lockstep
    assert live.frames_sent > 100
