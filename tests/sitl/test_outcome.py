"""The criteria can fail: judged on hand-made records."""

from sitl.sim.outcome import Touchdown, evaluate_criteria
from sitl.config.scenario import Expect, TouchdownBox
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
    from sitl.sim.flight import FlightModel
    from sitl.sim.loop import Stop
    from sitl.world.missions import approach_mission
    from sitl.sim.outcome import Monitor
    from sitl.config.scenario import Approach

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
    assert stop.value.reason == "crashed"
