"""ArduPlane missions written by hand as other people write them, flown for real in JSBSim: every
one lands on the runway or goes around; none times out, and none crosses fields on its wheels."""

import math

import pytest

from sitl.sim.closed_loop import fly
from sitl.world.setup import prepare
from tests.sitl import foreign_missions as fm


def _fly(tmp_path, rows, extra=""):
    mission = fm.write(tmp_path / "m.waypoints", rows)
    out = fly(prepare(fm.scenario(tmp_path, mission, extra)))
    return out.result.to_dict(), out.record.trajectory


def _event_time(r, text):
    return next(e["time_s"] for e in r["events"] if text in e["text"])


def test_loiter_time_param3_is_a_direction_not_a_radius(tmp_path, data_dir):
    r, _ = _fly(tmp_path, fm.circuit_rows(loiter=(19, 30, 0, 1)))
    assert r["outcome"] == "landed", r["reason"]
    on_circle = next(e for e in r["events"] if e["text"].startswith("item 4: on the loiter circle"))
    # WP_LOITER_RAD (60 m), widened to what 30 deg of bank allows at 28 m/s - never 1 m.
    assert "(152 m)" in on_circle["text"]
    assert _event_time(r, "item 4 done") - on_circle["time_s"] == pytest.approx(30.0, abs=0.05)
    assert r["runway"]["elevation_m"] == pytest.approx(fm.HOME[2])


@pytest.mark.parametrize("loiter", [(18, 1, 0, -150), (31, 0, -100, 0), (17, 0, 0, 0)],
                         ids=["turns", "to-alt", "unlim"])
def test_other_loiters(tmp_path, loiter, data_dir):
    r, _ = _fly(tmp_path, fm.circuit_rows(loiter=loiter), "limits: {max_sim_time_s: 400}\n")
    if loiter[0] == 17:  # LOITER_UNLIM never ends by itself: the run times out circling, in the air
        assert r["outcome"] == "timeout" and r["phases"][-1]["phase"] == "loiter"
        return
    assert r["outcome"] == "landed", r["reason"]


def test_circuit_in_crosswind_and_turbulence_lands_or_goes_around(tmp_path, data_dir):
    r, _ = _fly(tmp_path, fm.circuit_rows(), "seed: 7\nwind: {crosswind_kt: 10, turbulence: light}\n")
    assert r["outcome"] in ("landed", "go-around"), r["reason"]
    assert r["wind"]["speed_kt"] == pytest.approx(10.0, abs=1e-6)


def test_glide_path_from_the_mission(tmp_path, data_dir):
    r, _ = _fly(tmp_path, fm.circuit_rows(final_m=1000.0, final_alt_m=55.0), "approach: {glide_path: mission}\n")
    assert r["outcome"] == "landed", r["reason"]
    assert r["glideslope"]["glideslope_deg"] == pytest.approx(math.degrees(math.atan2(55.0, 1000.0)), abs=1e-3)
    assert r["touchdown"]["in_touchdown_zone"]


def test_non_zero_relative_land_altitude_keeps_the_ground_at_home(tmp_path, data_dir):
    # The NAV_LAND 50 m above home: the runway stays at home's elevation, the takeoff completes
    # in the air above 40 m, and the landing aims at the ground.
    r, tr = _fly(tmp_path, fm.circuit_rows(land_alt_m=50.0))
    assert r["runway"]["elevation_m"] == pytest.approx(fm.HOME[2])
    assert any("+50.0 m from the ground" in a for a in r["runway"]["assumptions"])
    t_done = _event_time(r, "item 1 done")
    i = min(range(len(tr["time_s"])), key=lambda k: abs(tr["time_s"][k] - t_done))
    assert tr["height_m"][i] >= 39.0
    assert r["outcome"] == "landed", r["reason"]


def test_terrain_frame_mission_flies(tmp_path, data_dir):
    rows = [r.replace("\t3\t", "\t10\t", 1) if r.split("\t")[2] == "3" else r for r in fm.circuit_rows()]
    assert sum(r.split("\t")[2] == "10" for r in rows) == 7
    r, _ = _fly(tmp_path, rows)
    assert r["outcome"] == "landed", r["reason"]


def test_return_to_launch_lands_through_do_land_start(tmp_path, data_dir):
    rows = fm.circuit_rows()
    rtl = [rows[0], rows[1], rows[2], fm.row(3, 2, 20), *[r for r in rows[6:]]]
    rtl = [str(i) + r[r.index("\t"):] for i, r in enumerate(rtl)]
    r, _ = _fly(tmp_path, rtl)
    assert r["outcome"] == "landed", r["reason"]
    texts = [e["text"] for e in r["events"]]
    assert "RTL: circling home" in texts
    assert any(t.startswith("RTL autoland: landing sequence from item 4") for t in texts)


def test_waypoint_below_the_ground_is_controlled_flight_into_terrain(tmp_path, data_dir):
    rows = fm.circuit_rows()
    rows[3] = fm.row(3, 3, 16, en=(1300, 700), alt=-30)
    r, _ = _fly(tmp_path, rows)
    assert r["outcome"] == "crash"
    assert "controlled flight into terrain" in r["reason"] and r["reason"].startswith("at ")
    assert r["sim_time_s"] < 200


def _final_leg(r, tr, roll_out_s=3.0):
    """Samples from the moment the aircraft was established on the final course (and had
    ``roll_out_s`` to roll out of the turn onto it) to touchdown."""
    t0 = _event_time(r, "established on the final course") + roll_out_s
    return [i for i, t in enumerate(tr["time_s"]) if t >= t0 and tr["phase"][i] in ("final", "flare")]


@pytest.mark.parametrize("seed", [3, 5])
def test_short_final_in_15_kt_crosswind_is_captured(tmp_path, seed, data_dir):
    # A 350 m final from a base turn at 40 m, 15 kt across it, light turbulence: the turn is
    # anticipated, the final is joined without S-turns, and the 15 deg limit holds once on it.
    r, tr = _fly(tmp_path, fm.circuit_rows(final_m=350.0, final_alt_m=40.0, loiter=(19, 5, 0, 1)),
                 f"seed: {seed}\nwind: {{crosswind_kt: 15, turbulence: light}}\n")
    assert r["outcome"] == "landed", r["reason"]
    leg = _final_leg(r, tr)
    assert len(leg) > 50
    assert max(abs(tr["roll_deg"][i]) for i in leg if tr["height_m"][i] > 15.0) <= 15.0 + 3.0  # limit + overshoot
    assert r["touchdown"]["on_runway"] and abs(r["touchdown"]["cross_track_m"]) < r["runway"]["width_m"] / 3
    assert any(e["text"].startswith("30 m gate: stable") for e in r["events"])


def test_final_turned_at_the_decision_height_goes_around_by_the_gate(tmp_path, data_dir):
    # The base turn at 25 m puts the turn onto final across the 30 m gate: not established there.
    r, _ = _fly(tmp_path, fm.circuit_rows(final_m=350.0, final_alt_m=25.0, loiter=(19, 5, 0, 1)),
                "seed: 3\nwind: {crosswind_kt: -15, turbulence: light}\n")
    assert r["outcome"] == "go-around", r["reason"]
    assert "30 m gate failed" in r["reason"] and "not established on the final course" in r["reason"]
    assert r["go_around"]["reason"].startswith("go-around: unstable approach, 30 m gate failed")
    assert r["touchdown"] is None
