"""Closed-loop decisions, one test per shipped scenario with an `expect:` block: JSBSim, the
autopilot, the renderer and the vision module in the companion's seat over MAVLink.

The default suite runs them at a reduced camera resolution and range to fit CI (CI_SETTINGS);
`make test-slow` runs the same matrix at the scenario files' own settings."""

from __future__ import annotations

import pytest

from sitl.sim.closed_loop import fly
from sitl.world.setup import prepare

SCENARIOS = ["cl-clear-6deg", "cl-dense-fog", "cl-map-offset-30m", "cl-nose-4deg", "cl-belly-4deg",
             "cl-crosswind-15kt", "cl-parallel-map-error"]
CI_SETTINGS = {"camera.width_px": 480, "camera.height_px": 270, "approach.start_distance_m": 700.0,
               "vision.start_distance_m": 700.0}


def _check(name: str, flown, min_found: float) -> None:
    r = flown.result.to_dict()
    failed = [c for c in r["criteria"] if not c["passed"]]
    assert r["passed"], f"{name}: {failed} (reason: {r['reason']}, vision: {r.get('vision', {}).get('decision')})"
    if name == "cl-nose-4deg":
        # Either outcome is acceptable, but a landing must rest on a runway that was really seen.
        decision = r["vision"]["decision"]
        if r["outcome"] == "landed":
            assert decision["action"] == "land"
            t = decision["time_s"]
            truth = flown.recorder.truth_table()
            i = min(range(len(truth["time_s"])), key=lambda k: abs(truth["time_s"][k] - t))
            assert truth["unoccluded_fraction"][i] > 0.5 and not truth["occluded"][i]
        else:
            assert r["outcome"] == "go-around" and decision["action"] == "abort"
    if name == "cl-parallel-map-error":
        # The module sees 16C straight ahead (offset and heading within limits): only the runway
        # check can abort, and it must say so.
        reasons = r["vision"]["decision"]["reasons"]
        assert any("wrong runway" in x and "16C" in x for x in reasons), reasons
    if name == "cl-clear-6deg":
        # Sidelines found from the first detection to the decision (below ~21 m they pass 45 deg
        # from vertical and the paper's rule stops measuring them, after the decision).
        t_decision = r["vision"]["decision"]["time_s"]
        found = [d.found for d, t in zip(flown.seat.onboard.detections, flown.seat.onboard_times(), strict=True)
                 if t is not None and t <= t_decision]
        first = found.index(True)
        assert sum(found[first:]) / len(found[first:]) > min_found


# The 4 deg approaches' reduced runs are left to `make test-slow` (with the full matrix, which checks
# the same): the default suite stays within its 15 minutes
CI_ONLY_SLOW = {"cl-belly-4deg", "cl-nose-4deg"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in CI_ONLY_SLOW else n
                                  for n in SCENARIOS])
def test_closed_loop_decision_ci(name, data_dir):
    _check(name, fly(prepare(name, CI_SETTINGS)), min_found=0.85)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_closed_loop_decision_full(name, data_dir):
    _check(name, fly(prepare(name)), min_found=0.95)


@pytest.mark.slow  # 17-26 s: the default suite stays within its 15 minutes
def test_the_matrix_fails_when_a_decision_is_wrong(data_dir):
    # Dense fog with a scenario that expects a landing: the run goes around, so the criteria fail.
    wrong = {"expect.outcome": "landed", "expect.decision": "land"}
    r = fly(prepare("cl-dense-fog", CI_SETTINGS | wrong)).result.to_dict()
    assert r["passed"] is False
    assert {c["name"] for c in r["criteria"] if not c["passed"]} == {"outcome", "vision_decision"}
