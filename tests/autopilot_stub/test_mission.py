import math

import pytest

from autopilot_stub import mission as ms
from sitl.world.missions import approach_mission
from sitl.config.scenario import Approach, MapOffset
from sitl.world.model import World, runway_from_ourairports


def test_shipped_missions_load_and_validate(root):
    files = sorted((root / "missions").glob("*.waypoints"))
    assert files, "no shipped missions"
    for f in files:
        m = ms.load_mission(f)
        assert m.index_of(ms.NAV_LAND) is not None, f


def test_circuit_is_arduplane_style(root):
    m = ms.load_mission(root / "missions" / "egfd-17-circuit.waypoints")
    cmds = [it.command for it in m.items]
    assert cmds.index(ms.NAV_TAKEOFF) < cmds.index(ms.DO_LAND_START) < cmds.index(ms.NAV_LAND)
    assert ms.NAV_LOITER_TURNS in cmds


def test_save_load_round_trip(tmp_path, data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    m = approach_mission(world, Approach())
    path = tmp_path / "m.waypoints"
    ms.save_mission(m, path)
    assert path.read_text().startswith("QGC WPL 110")
    back = ms.load_mission(path)
    assert [it.command for it in back.items] == [it.command for it in m.items]
    for a, b in zip(back.items, m.items, strict=True):
        assert a.lat_deg == pytest.approx(b.lat_deg, abs=1e-6)
        assert a.alt_m == pytest.approx(b.alt_m, abs=1e-3)


def test_unsupported_command_is_named_with_its_index(tmp_path):
    p = tmp_path / "rtl.waypoints"
    p.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t52.81\t-4.13\t6\t1\n"
        "1\t0\t3\t16\t0\t0\t0\t0\t52.80\t-4.12\t100\t1\n"
        "2\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1\n"
    )
    with pytest.raises(ms.MissionError) as exc:
        ms.load_mission(p)
    assert exc.value.index == 2
    assert "MAV_CMD_NAV_RETURN_TO_LAUNCH (20)" in str(exc.value)


def test_malformed_file(tmp_path):
    p = tmp_path / "bad.waypoints"
    p.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\n")
    with pytest.raises(ms.MissionError, match="not a QGC WPL 110 file"):
        ms.load_mission(p)


def test_approach_mission_geometry(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    ap = Approach(glideslope_deg=8.0, start_distance_m=2500.0, aim_point_m=120.0)
    m = approach_mission(world, ap)
    fix, land = m.items[1], m.items[3]
    assert m.items[2].command == ms.DO_LAND_START and land.command == ms.NAV_LAND
    f = world.geodetic_to_runway(fix.lat_deg, fix.lon_deg, 0.0)
    la = world.geodetic_to_runway(land.lat_deg, land.lon_deg, 0.0)
    assert f[0] == pytest.approx(-2500.0, abs=0.1) and la[0] == pytest.approx(120.0, abs=0.1)
    # The fix is on the glide path to the aim point.
    assert fix.alt_m == pytest.approx((2500 + 120) * math.tan(math.radians(8.0)), abs=0.01)


def test_map_offset_shifts_the_believed_runway(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    m = approach_mission(world, Approach(map_offset=MapOffset(lateral_m=30.0)))
    land = m.items[3]
    rwy = world.geodetic_to_runway(land.lat_deg, land.lon_deg, 0.0)
    assert rwy[1] == pytest.approx(30.0, abs=0.05)
