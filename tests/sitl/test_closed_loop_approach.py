"""Closed-loop flights: JSBSim and the autopilot, judged on the true runway."""

import pytest

from sitl.sim.closed_loop import fly as fly_prepared
from sitl.world.setup import prepare


def fly(**overrides):
    return fly_prepared(prepare("flight-only", overrides)).result.to_dict()


@pytest.mark.parametrize("gs", [4.0, 6.0, 8.0, 10.0])
@pytest.mark.parametrize("windy", [False, True], ids=["calm", "xwind10kt-light-turb"])
def test_glideslopes_land_safely(gs, windy, data_dir):
    ov = {"approach.glideslope_deg": gs}
    if windy:
        ov |= {"wind.crosswind_kt": 10.0, "wind.turbulence": "light", "seed": 11}
    r = fly(**ov)
    assert r["outcome"] == "landed", r["reason"]
    assert r["glideslope"]["deviation_deg_rms"] < 0.5
    assert r["glideslope"]["samples"] > 1000  # it really tracked the glide path for a while
    td = r["touchdown"]
    assert td["sink_rate_m_s"] < 3.0
    assert td["on_runway"] and td["in_touchdown_zone"]
    assert abs(td["cross_track_m"]) < r["runway"]["width_m"] / 4
    if windy:
        assert r["wind"]["speed_kt"] == pytest.approx(10.0, abs=1e-6)
        assert r["wind"]["turbulence"] == "light"


def test_go_around_at_30_m_climbs_away(data_dir):
    r = fly(**{"approach.go_around_at_height_m": 30.0, "approach.glideslope_deg": 10.0})
    assert r["outcome"] == "go-around"
    ga = r["go_around"]
    # Commanded over MAVLink by the companion at the first 10 Hz position report at or below 30 m,
    # flown from the vehicle's next 50 Hz tick: a few tenths of a metre below 30 at 3.9 m/s sink.
    assert 28.5 <= ga["height_m"] <= 30.0
    cmds = r["mavlink"]["commands"]
    assert [c["command"] for c in cmds] == ["MAV_CMD_DO_GO_AROUND"] and cmds[0]["result"] == "ACCEPTED"
    assert not ga["touched_down"] and r["touchdown"] is None
    assert ga["min_height_after_m"] > 15.0
    assert ga["max_height_after_m"] > 100.0
    assert [p["phase"] for p in r["phases"]][-2:] == ["go-around", "loiter"]


def test_circuit_mission_flies_to_touchdown(data_dir):
    r = fly_prepared(prepare("scenarios/circuit.yaml")).result.to_dict()
    assert r["outcome"] == "landed", r["reason"]
    phases = [p["phase"] for p in r["phases"]]
    for expected in ("takeoff", "cruise", "loiter", "approach", "final", "flare", "rollout", "landed"):
        assert expected in phases
    assert r["touchdown"]["in_touchdown_zone"] and r["touchdown"]["sink_rate_m_s"] < 3.0


def test_foreign_mission_with_msl_altitudes_flies(tmp_path, data_dir):
    # Written by hand as another ground station would: absolute (MSL) altitudes, a comment line,
    # a DO_CHANGE_SPEED, and a field that is not in the runway data: the runway is derived.
    mission = tmp_path / "field.waypoints"
    mission.write_text(
        "QGC WPL 110\n"
        "# straight-in to a farm strip\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t51.000000\t-1.000000\t80.0\t1\n"
        "1\t0\t0\t16\t0\t0\t0\t0\t50.980000\t-1.000000\t380.0\t1\n"
        "2\t0\t2\t178\t0\t24\t-1\t0\t0\t0\t0\t1\n"
        "3\t0\t0\t16\t0\t0\t0\t0\t50.985000\t-1.000000\t300.0\t1\n"
        "4\t0\t2\t189\t0\t0\t0\t0\t0\t0\t0\t1\n"
        "5\t0\t0\t21\t100\t0\t0\t0\t51.000000\t-1.000000\t80.0\t1\n"
    )
    sc = tmp_path / "s.yaml"
    sc.write_text(f"name: farm\nmission: {mission}\napproach: {{glideslope_deg: 6}}\n")
    r = fly_prepared(prepare(sc)).result.to_dict()
    assert r["runway"]["source"] == "mission"
    assert r["outcome"] == "landed", r["reason"]
    assert r["touchdown"]["sink_rate_m_s"] < 3.0


def test_gusts_are_really_applied(data_dir):
    out = fly_prepared(prepare("flight-only", {"wind.gust_kt": 12.0, "seed": 5}))
    r = out.result.to_dict()
    gusts = r["wind"]["gusts"]
    assert len(gusts) >= 3  # a 150 s approach with a gust every ~17 s
    # The air really moved: the recorded total wind departs from the (calm) steady wind by
    # several m/s during the gusts.
    import math

    tr = out.record.trajectory
    wind = [math.hypot(n, e) for n, e in zip(tr["wind_north_m_s"], tr["wind_east_m_s"], strict=True)]
    assert max(wind) > 3.0
    assert r["outcome"] == "landed" and r["touchdown"]["sink_rate_m_s"] < 3.0


def test_time_limit_gives_timeout(data_dir):
    r = fly(**{"limits.max_sim_time_s": 20.0})
    assert r["outcome"] == "timeout"
    assert r["sim_time_s"] == 20.0
    assert r["passed"] is False  # the default scenario expects a landing


def test_same_seed_same_result_different_seed_different_turbulence(data_dir):
    ov = {"wind.crosswind_kt": 8.0, "wind.turbulence": "moderate", "wind.gust_kt": 5.0}
    a = fly_prepared(prepare("flight-only", ov | {"seed": 3}))
    b = fly_prepared(prepare("flight-only", ov | {"seed": 3}))
    c = fly_prepared(prepare("flight-only", ov | {"seed": 4}))
    assert a.result == b.result and a.record.trajectory == b.record.trajectory
    assert a.record.trajectory["wind_east_m_s"] != c.record.trajectory["wind_east_m_s"]


@pytest.mark.parametrize("wind", [{}, {"wind.crosswind_kt": 10.0, "wind.turbulence": "light"}])
def test_a_conventional_3_deg_approach_lands_in_the_touchdown_zone(wind, data_dir):
    r = fly(**{"approach.glideslope_deg": 3.0, **wind})  # EGFD 17 is 46 m wide
    assert r["outcome"] == "landed" and r["passed"], r["reason"]
    assert r["touchdown"]["in_touchdown_zone"] and r["glideslope"]["glideslope_deg"] == pytest.approx(3.0)
