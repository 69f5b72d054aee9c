"""Which runway the module tracks: the layout from a bank's meta, GNSS offsets, the decision's check."""

from __future__ import annotations

import math

import pytest

from vision.decision import Action, DecisionConfig, DecisionMaker, decide
from vision.layout import Neighbour, RunwayLayout, tracked_runway
from vision.types import Detection, Line, Sideline, Status, Telemetry

CFG = DecisionConfig(decision_height_m=30.0, window_frames=10)
SIDE = Sideline(Line(100.0, 0.3))
# KSEA 16L as the rig's runway data has it: 16C 226 m to the right, 16R 754 m (landing south)
SEA = RunwayLayout(47.46, -122.30, 180.0, (Neighbour("16C", 226.0), Neighbour("16R", 754.0),
                                           Neighbour("34R", 0.0, 3000.0, 180.0)))


def det(i: int, off: float) -> Detection:
    return Detection(i, Status.TRACKING, 0.9, left=SIDE, right=SIDE, lateral_offset_m=off, heading_error_deg=0.3)


def _decide(module_offset_m: float, gnss_offset_m: float | None, layout: RunwayLayout | None = SEA):
    return decide([det(i, module_offset_m) for i in range(10)], CFG, 29.0, gnss_offsets_m=[gnss_offset_m] * 10,
                  layout=layout)


def test_the_neighbour_straight_ahead_with_a_map_error_of_the_spacing_is_the_wrong_runway() -> None:
    # the autopilot flies 226 m right of 16L: the module sees 16C ahead (offset +0.2 m), GNSS says +226 m
    d = _decide(0.21, 226.0)
    assert d.action is Action.ABORT
    assert d.reasons[0].startswith("wrong runway") and "16C" in d.reasons[0], d.reasons
    assert _decide(0.21, 226.0, layout=None).action is Action.LAND  # the check is what aborts


def test_the_intended_runway_seen_from_off_the_centreline_is_not_the_wrong_runway() -> None:
    # a 30 m map error at 16L: the module sees 16L 30 m to its left, GNSS agrees: too far off, not wrong
    d = _decide(30.0, 30.0)
    assert d.action is Action.ABORT
    assert not any("wrong runway" in r for r in d.reasons) and any("lateral offset +30.0" in r for r in d.reasons)
    assert _decide(0.5, 1.5).action is Action.LAND  # on the centreline: land


@pytest.mark.parametrize("gnss, wrong", [(112.0, False), (114.0, True), (-226.0, False), (600.0, True)])
def test_the_boundary_is_half_the_spacing(gnss: float, wrong: bool) -> None:
    # seen centreline p = gnss - 0: nearer 16C (226) than 16L (0) beyond 113 m; nothing on the left
    d = _decide(0.0, gnss)
    assert any("wrong runway" in r for r in d.reasons) is wrong, d.reasons


def test_without_gnss_the_check_is_not_made() -> None:
    assert _decide(0.2, None).action is Action.LAND


def test_non_parallel_neighbours_are_not_candidates() -> None:
    assert tracked_runway(0.0, SEA) is None
    assert tracked_runway(740.0, SEA).designator == "16R"
    cross = RunwayLayout(neighbours=(Neighbour("07", 200.0, 500.0, 90.0),))
    assert tracked_runway(200.0, cross) is None


def test_gnss_lateral_offset_from_the_threshold() -> None:
    lay = RunwayLayout(47.46, -122.30, 180.0)  # landing south: right is west
    # WGS84 at 47.46 N: one degree of longitude is 75.44 km (prime vertical radius 6,388.9 km)
    n = 6_378_137.0 / math.sqrt(1 - 6.69437999014e-3 * math.sin(math.radians(47.46)) ** 2)
    west_100m = -122.30 - math.degrees(100.0 / (n * math.cos(math.radians(47.46))))
    assert lay.lateral_offset_m(47.45, west_100m) == pytest.approx(100.0, abs=0.01)
    north = RunwayLayout(0.0, 10.0, 0.0)  # landing north: right is east (equator: 6,378.137 km)
    assert north.lateral_offset_m(0.01, 10.0 + math.degrees(50.0 / 6_378_137.0)) == pytest.approx(50.0, abs=0.01)
    assert RunwayLayout().lateral_offset_m(0.0, 0.0) is None


def test_decision_maker_takes_the_gnss_offset_from_telemetry() -> None:
    dm = DecisionMaker(CFG, SEA)
    out = None
    for i, h in enumerate([60, 55, 50, 45, 42, 40, 38, 36, 34, 32, 29.0]):
        out = dm.update(det(i, 0.2), Telemetry(height_above_runway_m=float(h), gnss_lateral_offset_m=226.0)) or out
    assert out is not None and out.action is Action.ABORT and "wrong runway" in out.reasons[0]


def test_layout_from_meta_and_its_errors() -> None:
    meta = {"threshold": {"lat_deg": 47.46, "lon_deg": -122.3, "heading_deg": 180.0},
            "layout": [{"designator": "16C", "lateral_offset_m": 226.0, "along_offset_m": 0.0,
                        "heading_deg_relative": 0.0}]}
    lay = RunwayLayout.from_meta(meta)
    assert lay.has_threshold and lay.neighbours == (Neighbour("16C", 226.0, 0.0, 0.0),)
    assert RunwayLayout.from_meta({}) == RunwayLayout()
    with pytest.raises(ValueError, match=r"bank.json: layout\[0\].lateral_offset_m must be a number"):
        RunwayLayout.from_meta({"layout": [{"designator": "16C", "lateral_offset_m": "far"}]}, "bank.json")
    with pytest.raises(ValueError, match=r"layout\[0\].designator"):
        RunwayLayout.from_meta({"layout": [{"lateral_offset_m": 1.0}]})
    with pytest.raises(ValueError, match="layout must be a list"):
        RunwayLayout.from_meta({"layout": "16C"})
    with pytest.raises(ValueError, match=r"threshold.lat_deg"):
        RunwayLayout.from_meta({"threshold": {"lat_deg": 95.0, "lon_deg": 0.0, "heading_deg": 0.0}})
