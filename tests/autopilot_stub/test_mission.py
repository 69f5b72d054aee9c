import math

import pytest

from autopilot_stub import mission as ms
from sitl.config.scenario import Approach, MapOffset
from sitl.world.missions import approach_mission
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


def test_unsupported_command_is_named_with_its_number_and_index(tmp_path):
    p = tmp_path / "servo.waypoints"
    p.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t52.81\t-4.13\t6\t1\n"
        "1\t0\t3\t16\t0\t0\t0\t0\t52.80\t-4.12\t100\t1\n"
        "2\t0\t2\t183\t5\t1500\t0\t0\t0\t0\t0\t1\n"
    )
    with pytest.raises(ms.MissionError) as exc:
        ms.load_mission(p)
    assert exc.value.index == 2
    assert "MAV_CMD_DO_SET_SERVO (183)" in str(exc.value)


def test_unsupported_frame_is_named(tmp_path):
    p = tmp_path / "ned.waypoints"
    p.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t52.81\t-4.13\t6\t1\n"
        "1\t0\t1\t16\t0\t0\t0\t0\t52.80\t-4.12\t100\t1\n"
    )
    with pytest.raises(ms.MissionError) as exc:
        ms.load_mission(p)
    assert exc.value.index == 1 and "MAV_FRAME_LOCAL_NED (1)" in str(exc.value)


def _items(*rows):
    home = ms.MissionItem(0, ms.NAV_WAYPOINT, ms.FRAME_GLOBAL, lat_deg=52.0, lon_deg=-4.0, alt_m=10.0)
    return ms.Mission((home,) + tuple(ms.MissionItem(i + 1, **r) for i, r in enumerate(rows)))


WP = {"command": ms.NAV_WAYPOINT, "lat_deg": 52.01, "lon_deg": -4.0, "alt_m": 100.0}


def test_terrain_and_relative_frames_convert_to_msl():
    for frame in (ms.FRAME_RELATIVE, ms.FRAME_RELATIVE_INT):
        assert ms.MissionItem(1, ms.NAV_WAYPOINT, frame, alt_m=50.0).alt_msl_m(10.0) == 60.0
    for frame in (ms.FRAME_GLOBAL, ms.FRAME_GLOBAL_INT):
        assert ms.MissionItem(1, ms.NAV_WAYPOINT, frame, alt_m=50.0).alt_msl_m(10.0) == 50.0
    for frame in (ms.FRAME_TERRAIN, ms.FRAME_TERRAIN_INT):
        it = ms.MissionItem(1, ms.NAV_WAYPOINT, frame, alt_m=50.0)
        assert it.terrain_relative
        assert it.alt_msl_m(10.0) == 60.0  # no terrain model: flat at home
        assert it.alt_msl_m(10.0, terrain_msl_m=200.0) == 250.0
    # Frame 10 is flown now, not refused.
    assert ms.validate_mission(_items(WP | {"frame": ms.FRAME_TERRAIN})) == []


def test_loiter_radius_and_direction_follow_arduplane():
    d = ms.WP_LOITER_RAD_DEFAULT_M
    assert d == 60.0
    # LOITER_TIME: param3 is only the direction; the radius is WP_LOITER_RAD.
    t = ms.MissionItem(1, ms.NAV_LOITER_TIME, param1=30, param3=1)
    assert t.loiter_radius_m(d) == 60.0 and t.loiter_clockwise()
    t_ccw = ms.MissionItem(1, ms.NAV_LOITER_TIME, param1=30, param3=-1)
    assert t_ccw.loiter_radius_m(d) == 60.0 and not t_ccw.loiter_clockwise()
    assert ms.MissionItem(1, ms.NAV_LOITER_TIME, param3=250).loiter_radius_m(d) == 60.0
    # TURNS and UNLIM: |param3| is the radius, its sign the direction; <= 1 m: WP_LOITER_RAD.
    for cmd in (ms.NAV_LOITER_TURNS, ms.NAV_LOITER_UNLIM):
        assert ms.MissionItem(1, cmd, param3=-150).loiter_radius_m(d) == 150.0
        assert not ms.MissionItem(1, cmd, param3=-150).loiter_clockwise()
        assert ms.MissionItem(1, cmd, param3=0).loiter_radius_m(d) == 60.0
        assert ms.MissionItem(1, cmd, param3=1).loiter_radius_m(d) == 60.0
    # LOITER_TO_ALT: param2 is the radius and direction, param1 heading-required.
    ta = ms.MissionItem(1, ms.NAV_LOITER_TO_ALT, param1=1, param2=-90)
    assert ta.loiter_radius_m(d) == 90.0 and not ta.loiter_clockwise() and ta.loiter_heading_required()
    assert ms.MissionItem(1, ms.NAV_LOITER_TIME, param2=1).loiter_heading_required()
    assert not ms.MissionItem(1, ms.NAV_LOITER_TURNS).loiter_heading_required()


def test_validate_mission_lists_every_problem():
    nan = float("nan")
    bad = _items(
        WP,
        {"command": ms.DO_JUMP, "frame": ms.FRAME_MISSION, "param1": 2, "param2": 3},  # to itself
        {"command": ms.DO_JUMP, "frame": ms.FRAME_MISSION, "param1": 42, "param2": 1},  # no such item
        WP | {"alt_m": nan},
        WP | {"alt_m": 1e6},
        {"command": ms.NAV_LOITER_TIME, "param1": -5, "lat_deg": 52.0, "lon_deg": -4.0},
    )
    problems = ms.validate_mission(bad)
    by_index = {p.index: p.message for p in problems}
    assert "itself" in by_index[2]
    assert "42" in by_index[3] and "1..6" in by_index[3]
    assert "finite" in by_index[4]
    assert "out of range" in by_index[5]
    assert "param1" in by_index[6]


def test_validate_mission_needs_home_and_a_nav_item():
    assert ms.validate_mission(ms.Mission(())) [0].index is None
    nohome = ms.Mission((ms.MissionItem(0, ms.NAV_WAYPOINT, ms.FRAME_GLOBAL), ms.MissionItem(1, **WP)))
    assert [p.index for p in ms.validate_mission(nohome)] == [0]
    only_do = _items({"command": ms.DO_LAND_START, "frame": ms.FRAME_MISSION})
    assert any("no NAV item" in p.message for p in ms.validate_mission(only_do))


def test_endless_jump_loop_without_nav_is_refused_but_a_counted_one_is_not():
    loop = _items(WP, {"command": ms.DO_CHANGE_SPEED, "frame": ms.FRAME_MISSION, "param2": 25},
                  {"command": ms.DO_JUMP, "frame": ms.FRAME_MISSION, "param1": 2, "param2": -1}, WP)
    problems = ms.validate_mission(loop)
    assert len(problems) == 1 and "forever" in problems[0].message and problems[0].index == 3
    counted = _items(WP, {"command": ms.DO_CHANGE_SPEED, "frame": ms.FRAME_MISSION, "param2": 25},
                     {"command": ms.DO_JUMP, "frame": ms.FRAME_MISSION, "param1": 2, "param2": 2}, WP)
    assert ms.validate_mission(counted) == []
    through_nav = _items(WP, {"command": ms.DO_JUMP, "frame": ms.FRAME_MISSION, "param1": 1, "param2": -1}, WP)
    assert ms.validate_mission(through_nav) == []  # an endless circuit flies: it has a NAV item


def test_return_to_launch_needs_no_position():
    m = _items(WP, {"command": ms.NAV_RETURN_TO_LAUNCH, "frame": ms.FRAME_MISSION})
    assert ms.validate_mission(m) == []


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
