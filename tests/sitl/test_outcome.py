"""The criteria can fail: judged on hand-made records."""

from sitl.outcome import Touchdown, evaluate_criteria
from sitl.scenario import Expect, TouchdownBox
from sitl.world import World, runway_from_ourairports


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
