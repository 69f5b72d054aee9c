"""Land / abort at the decision height from constructed detection histories."""

from __future__ import annotations

import pytest

from vision.decision import Action, DecisionConfig, DecisionMaker, decide
from vision.types import Detection, Line, Sideline, Status, Telemetry

CFG = DecisionConfig(decision_height_m=30.0, window_frames=10, min_found_fraction=0.8, min_confidence=0.6,
                     max_lateral_offset_m=5.0, max_heading_error_deg=5.0)
SIDE = Sideline(Line(100.0, 0.3))


def det(i: int, found: bool = True, conf: float = 0.9, off: float | None = 1.0, head: float | None = 0.5) -> Detection:
    if not found:
        return Detection(i, Status.LOST, 0.0)
    return Detection(i, Status.TRACKING, conf, left=SIDE, right=SIDE, lateral_offset_m=off, heading_error_deg=head)


def test_land_when_everything_is_within_limits() -> None:
    d = decide([det(i) for i in range(10)], CFG, 29.0)
    assert d.action is Action.LAND and d.land and d.found_fraction == 1.0
    assert d.lateral_offset_m == pytest.approx(1.0) and d.reasons == ("all criteria met",)


@pytest.mark.parametrize("history, reason", [
    ([det(i, off=7.0) for i in range(10)], "lateral offset +7.0 m"),
    ([det(i, head=-6.5) for i in range(10)], "heading error -6.5 deg"),
    ([det(i, found=i % 3 != 0) for i in range(10)], "runway found in 60%"),
    ([det(i, conf=0.4) for i in range(10)], "mean confidence 0.40"),
    ([det(i, off=None, head=None) for i in range(10)], "no lateral offset"),
    ([det(i) for i in range(4)], "only 4 of 10 frames"),
])
def test_abort_names_the_failed_criterion(history, reason) -> None:
    d = decide(history, CFG, 30.0)
    assert d.action is Action.ABORT and any(reason in r for r in d.reasons), d.reasons


def test_median_ignores_one_stray_frame() -> None:
    hist = [det(i) for i in range(9)] + [det(9, off=40.0)]
    assert decide(hist, CFG).action is Action.LAND


def test_decision_maker_decides_once_at_the_decision_height() -> None:
    dm = DecisionMaker(CFG)
    out = []
    for i, h in enumerate([80, 60, 50, 45, 40, 38, 36, 34, 32, 31, 29.5, 25, 20]):
        out.append(dm.update(det(i), Telemetry(height_above_runway_m=float(h))))
    decisions = [o for o in out if o is not None]
    assert len(decisions) == 1 and out[10] is decisions[0]
    assert decisions[0].action is Action.LAND and decisions[0].height_m == 29.5
    assert dm.update(det(13), None) is None  # no telemetry: no decision


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="window_frames"):
        DecisionConfig(window_frames=0)
    with pytest.raises(ValueError, match="min_found_fraction"):
        DecisionConfig(min_found_fraction=1.5)


@pytest.mark.parametrize("history, absent, present", [
    # 0.5999 rounds to 0.60 at two decimals: the message must not read "0.60 < 0.60"
    ([det(i, conf=0.5999) for i in range(10)], "0.60 < 0.60", "mean confidence 0.5999 < 0.6000"),
    ([det(i, off=5.04) for i in range(10)], "+5.0 m beyond +-5.0 m", "lateral offset +5.04 m beyond +-5.00 m"),
    ([det(i, head=-5.01) for i in range(10)], "-5.0 deg beyond +-5.0 deg", "heading error -5.01 deg beyond +-5.00 deg"),
])
def test_failing_value_is_never_printed_on_its_threshold(history, absent, present) -> None:
    d = decide(history, CFG, 30.0)
    assert d.action is Action.ABORT
    assert not any(absent in r for r in d.reasons), d.reasons
    assert any(present in r for r in d.reasons), d.reasons


def test_found_fraction_just_below_the_threshold_prints_apart() -> None:
    cfg = DecisionConfig(window_frames=1000, min_found_fraction=0.8, min_confidence=0.0)
    hist = [det(i, found=i >= 201) for i in range(1000)]  # 79.9 % found
    d = decide(hist, cfg, 30.0)
    assert any("runway found in 79.9% of frames < 80.0%" in r for r in d.reasons), d.reasons


def test_a_mean_exactly_on_the_threshold_passes_despite_float_noise() -> None:
    # the mean of these is 0.6 in exact arithmetic, 0.6 - 1e-16 in floats
    confs = [0.9, 0.4, 0.5, 0.5, 0.8, 0.9, 0.7, 0.1, 0.8, 0.4]
    hist = [det(i, conf=c) for i, c in enumerate(confs)]
    assert sum(confs) / 10 < 0.6  # the float noise this test is about
    d = decide(hist, CFG, 30.0)
    assert not any("confidence" in r for r in d.reasons), d.reasons
