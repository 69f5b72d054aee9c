"""The criteria can fail: judged on hand-made records."""

import pytest

from sitl.config.scenario import Expect, TouchdownBox
from sitl.sim.outcome import Touchdown, evaluate_criteria
from sitl.world.model import World, runway_from_ourairports


def _td(along, cross, sink):
    return Touchdown(0.0, along, cross, sink, 20.0, 20.0, 1.0, 0.0, 0.0, True, True)


def test_criteria_pass_and_fail(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    expect = Expect(outcome="landed", touchdown=TouchdownBox(), max_sink_rate_m_s=3.0, max_glideslope_error_deg_rms=0.5)
    glide = {"deviation_deg_rms": 0.1}
    ok = evaluate_criteria(expect, world, "landed", _td(150.0, 2.0, 1.0), glide)
    assert all(c["passed"] for c in ok) and len(ok) == 4
    bad = evaluate_criteria(expect, world, "landed", _td(900.0, 15.0, 3.5), {"deviation_deg_rms": 0.8})
    assert {c["name"] for c in bad if not c["passed"]} == {"touchdown_box", "max_sink_rate", "glideslope_tracking"}
    ga = evaluate_criteria(expect, world, "go-around", None, glide)
    assert {c["name"] for c in ga if not c["passed"]} == {"outcome", "touchdown_box", "max_sink_rate"}


def test_flying_into_the_ground_is_a_crash(data_dir):
    import pytest

    from autopilot_stub.autopilot import Autopilot
    from autopilot_stub.state import Controls
    from sitl.config.scenario import Approach
    from sitl.sim.flight import FlightModel
    from sitl.sim.loop import Stop
    from sitl.sim.outcome import Monitor
    from sitl.world.missions import approach_mission

    world = World(runway_from_ourairports("EGFD", "17"))
    mission = approach_mission(world, Approach())
    fm = FlightModel()
    lat, lon, _ = world.runway_to_geodetic(-300.0, 0.0, 0.0)
    fm.initialise_airborne(lat, lon, world.runway.elevation_m + 25.0, world.runway.elevation_m,
                           world.runway.heading_deg, 22.0, -6.0, 1.0, seed=1)
    monitor = Monitor(world, Autopilot(mission))
    fm.apply(Controls(elevator=1.0, throttle=1.0, flap=1.0))  # full nose-down, full power
    with pytest.raises(Stop) as stop:
        for _ in range(120 * 30):
            fm.step()
            monitor.on_fdm_step(fm)
    assert stop.value.reason == "crash" and stop.value.detail.startswith("at ")


def _gear(along, cross, length=1000.0, width=30.0):
    from sitl.sim.outcome import GearOnRunway

    return GearOnRunway(along, cross, 1.0, length, width)


def _touch(gear, sink):
    from sitl.sim.outcome import Touchdown

    return Touchdown(12.0, gear.along_m, gear.cross_m, sink, 22.0, 22.0, 2.0, 0.0, 0.0, gear.on_surface,
                     0 <= gear.along_m <= 300, gear.before_threshold, gear.past_far_end, gear.off_side)


# (along, cross, sink) -> the outcome the touchdown alone decides (None: a landing so far).
TOUCHDOWN_PATHS = [
    ((150.0, 2.0, 0.6), None),
    ((-20.0, 0.0, 0.6), "undershoot"),
    ((1010.0, 0.0, 0.6), "runway-excursion"),
    ((150.0, 14.5, 0.6), "runway-excursion"),  # centre 14.5 m off: the outer wheel is past the 15 m edge
    ((150.0, 2.0, 3.5), "hard-landing"),
    ((150.0, 2.0, 6.0), "crash"),
    ((-20.0, 0.0, 6.0), "crash"),  # a gear failure is a crash wherever it happens
]


@pytest.mark.parametrize(("where", "expected"), TOUCHDOWN_PATHS)
def test_every_touchdown_path_says_what_its_flags_say(where, expected):
    from sitl.sim.outcome import touchdown_verdict

    gear = _gear(where[0], where[1])
    td = _touch(gear, where[2])
    v = touchdown_verdict(td, gear.where())
    assert (v.reason if v else None) == expected
    text = v.detail if v else gear.where()
    # The words and the flags come from the same tests: they cannot disagree.
    assert ("main gear on the runway" in text) == gear.on_surface
    assert ("short of the threshold" in text) == gear.before_threshold
    assert ("past the far end" in text) == gear.past_far_end
    assert ("beyond the" in text and "edge" in text) == gear.off_side
    assert td.on_runway == gear.on_surface
    if v is not None:
        assert v.detail.startswith("at 12.0 s")


@pytest.mark.parametrize(("stop_at", "expected", "words"), [
    ((400.0, 1.0), "landed", "stopped on the runway"),
    ((400.0, -16.0), "runway-excursion", "lateral"),
    ((1020.0, 0.0), "runway-excursion", "overrun"),
])
def test_every_rollout_path_says_what_its_flags_say(stop_at, expected, words):
    from sitl.sim.outcome import landed_verdict

    td = _touch(_gear(150.0, 1.0), 0.6)
    v = landed_verdict(td, _gear(*stop_at))
    assert v.reason == expected and words in v.detail
    assert ("stopped on the runway" in v.detail) == (expected == "landed")


def test_outcomes_are_the_scenario_vocabulary():
    from typing import get_args

    from sitl.sim.outcome import OUTCOMES

    allowed = set(get_args(get_args(Expect.model_fields["outcome"].annotation)[0]))
    assert set(OUTCOMES) <= allowed


def test_wing_strike_on_takeoff_is_a_crash_with_time_and_cause(data_dir):
    from autopilot_stub.autopilot import Autopilot
    from autopilot_stub.guidance import Phase
    from autopilot_stub.state import Controls
    from sitl.config.scenario import Approach
    from sitl.sim.flight import FlightModel
    from sitl.sim.loop import Stop
    from sitl.sim.outcome import Monitor
    from sitl.world.missions import approach_mission

    world = World(runway_from_ourairports("EGFD", "17"))
    fm = FlightModel()
    lat, lon, _ = world.runway_to_geodetic(300.0, 0.0, 0.0)
    fm.initialise_airborne(lat, lon, world.runway.elevation_m + 4.0, world.runway.elevation_m,
                           world.runway.heading_deg, 22.0, 0.0, 0.3, seed=1)
    ap = Autopilot(approach_mission(world, Approach()))
    ap.phase = Phase.TAKEOFF  # just off the ground, climbing out
    monitor = Monitor(world, ap)
    fm.apply(Controls(aileron=-1.0, rudder=-1.0, throttle=0.3, flap=0.3))  # full left roll
    with pytest.raises(Stop) as stop:
        for _ in range(120 * 10):
            fm.step()
            monitor.on_fdm_step(fm)
    assert stop.value.reason == "crash"
    assert "wing strike: the left wingtip" in stop.value.detail and "(takeoff)" in stop.value.detail
    assert stop.value.detail.startswith("at ")


@pytest.mark.parametrize(("offset", "expected"), [({"lateral_m": 30.0}, "runway-excursion"),
                                                   ({"longitudinal_m": -250.0}, "undershoot")])
def test_touching_down_off_the_pavement_is_never_landed(offset, expected, data_dir):
    from sitl.sim.closed_loop import fly
    from sitl.world.setup import prepare

    ov = {f"approach.map_offset.{k}": v for k, v in offset.items()}
    r = fly(prepare("flight-only", ov)).result.to_dict()
    assert r["outcome"] == expected, r["reason"]
    assert r["touchdown"]["on_runway"] is False
    assert "main gear on the runway" not in r["reason"]
