"""Stabilised-approach gates: judged once per gate on the way down, each check can fail alone,
and a failure names its gate and check."""

import math

import pytest

from autopilot_stub.autopilot import Autopilot
from autopilot_stub.guidance import GlidePath, Phase
from autopilot_stub.state import AircraftState
from sitl.config.scenario import Approach
from sitl.world.missions import approach_mission
from sitl.world.model import World, runway_from_ourairports


def _state(world, along, cross, height, roll_deg=0.0, airspeed=22.0, sink=2.3):
    lat, lon, alt = world.runway_to_geodetic(along, cross, height)
    psi = math.radians(world.runway.heading_deg)
    return AircraftState(0.0, lat, lon, alt, height, 22 * math.cos(psi), 22 * math.sin(psi), sink,
                         math.radians(roll_deg), 0.0, psi, 0.0, 0.0, 0.0, airspeed, 0.05, 0.0, False)


@pytest.fixture()
def rig(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    ap = Autopilot(approach_mission(world, Approach()))
    aim = world.enu.to_enu(*world.runway_to_geodetic(100.0, 0.0, 0.0))
    home_aim = ap.frame.to_enu(*world.enu.to_geodetic(aim))
    ap.glide = GlidePath(float(home_aim[0]), float(home_aim[1]), world.runway.elevation_m,
                         math.radians(world.runway.heading_deg), math.radians(6.0))
    ap.phase = Phase.FINAL
    ap.final_established = True
    return world, ap


def _judge(world, ap, along, cross, **kw):
    h = (100.0 - along) * math.tan(math.radians(6.0))
    s = _state(world, along, cross, h, **kw)
    e, n, _ = ap.frame.to_enu(s.lat_deg, s.lon_deg, 0.0)
    ap.e, ap.n = float(e), float(n)
    ap._gate_last_height_m = h + 1.0  # one metre above: this tick crosses the gate below
    return ap._stabilised_gates(s, cross, 2.3)


def test_stable_approach_passes_every_gate(rig):
    world, ap = rig
    along_30m = 100.0 - 29.9 / math.tan(math.radians(6.0))
    assert _judge(world, ap, along_30m, 1.0) is None
    assert any(e.text.startswith("30 m gate: stable") for e in ap.events)


@pytest.mark.parametrize(("kw", "check"), [
    ({"cross": 20.0}, "lateral"),
    ({"roll_deg": 25.0}, "bank"),
    ({"airspeed": 17.0}, "airspeed"),
    ({"airspeed": 31.0}, "airspeed"),
    ({"sink": 5.5}, "sink"),
])
def test_each_check_fails_alone_and_is_named(rig, kw, check):
    world, ap = rig
    along_30m = 100.0 - 29.9 / math.tan(math.radians(6.0))
    cross = kw.pop("cross", 1.0)
    failed = _judge(world, ap, along_30m, cross, **kw)
    assert failed is not None and failed.startswith("30 m gate failed")
    assert [part.split(":")[0] for part in failed.split(" - ")[1].split("; ")] == [check]


def test_not_established_or_not_captured_fails(rig):
    world, ap = rig
    along_30m = 100.0 - 29.9 / math.tan(math.radians(6.0))
    ap.final_established = False
    ap.phase = Phase.APPROACH
    failed = _judge(world, ap, along_30m, 1.0)
    assert "lateral: not established" in failed and "vertical: glide path not captured" in failed


def test_a_gate_is_judged_once_and_not_when_the_leg_starts_below_it(rig):
    world, ap = rig
    along = 100.0 - 29.9 / math.tan(math.radians(6.0))
    s = _state(world, along, 20.0, 29.9)
    ap._gate_last_height_m = None  # the landing leg starts here, below the 30 m gate
    assert ap._stabilised_gates(s, 20.0, 2.3) is None
    assert ap._stabilised_gates(s, 20.0, 2.3) is None  # and it is not judged later either
