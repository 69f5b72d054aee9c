"""The vision module decides the approach in the closed loop: JSBSim, the autopilot, the rendered
camera and the onboard computer over MAVLink, at 640x360 and 10 fps from 1500 m (about a minute
of wall time each).

* Clear weather on the 6 degree glide path: the sidelines are tracked down to the decision
  height (30 m, where they are 35-40 degrees from vertical), the decision is LAND and it lands.
* Dense fog (150 m visibility, below the ~290 m slant range at the decision height): the runway
  is not seen, ABORT, go-around.
* Map error: the autopilot believes the runway 30 m to the right of where it is and flies 30 m
  off the real centreline; the vision module sees it and ABORTs on the offset.
"""

from __future__ import annotations

import pytest

from sitl.sim.closed_loop import fly
from sitl.world.setup import prepare

pytestmark = pytest.mark.slow

BASE = {"vision.enabled": True, "camera.width_px": 640, "camera.height_px": 360, "camera.fps": 10,
        "vision.start_distance_m": 1500}


def _run(**overrides) -> dict:
    return fly(prepare("flight-only", BASE | overrides)).result.to_dict()


def _commands(r: dict) -> list[str]:
    return [c["command"] for c in r["mavlink"]["commands"]]


def test_clear_weather_lands_on_vision(data_dir) -> None:
    r = _run()
    v = r["vision"]
    d = v["decision"]
    assert d["action"] == "land", d["reasons"]
    assert 28.0 <= d["height_m"] <= 30.0
    assert d["found_fraction"] >= 0.9 and d["mean_confidence"] >= 0.7
    assert abs(d["lateral_offset_m"]) < 1.5 and abs(d["heading_error_deg"]) < 1.0
    assert v["command"]["command"] == "NAV_LAND" and v["command"]["result"] == "ACCEPTED"
    assert r["outcome"] == "landed", r["reason"]
    assert r["touchdown"]["on_runway"] and abs(r["touchdown"]["cross_track_m"]) < 2.0
    assert "MAV_CMD_DO_GO_AROUND" not in _commands(r)


def test_dense_fog_goes_around(data_dir) -> None:
    r = _run(**{"weather.visibility_m": 150.0})
    d = r["vision"]["decision"]
    assert d["action"] == "abort"
    assert d["found_fraction"] < 0.8 and d["mean_confidence"] < 0.6, d
    assert r["vision"]["command"]["command"] == "DO_GO_AROUND" and r["vision"]["command"]["result"] == "ACCEPTED"
    assert r["outcome"] == "go-around", r["reason"]
    assert r["touchdown"] is None and r["go_around"]["min_height_after_m"] > 15.0


def test_map_offset_seen_and_aborted_on_the_offset(data_dir) -> None:
    r = _run(**{"approach.map_offset.lateral_m": 30.0})
    d = r["vision"]["decision"]
    assert d["action"] == "abort"
    # the aircraft really is ~30 m right of the centreline, and the vision module measures it
    assert d["lateral_offset_m"] == pytest.approx(30.0, abs=5.0), d
    assert any("lateral offset +" in reason for reason in d["reasons"]), d["reasons"]
    assert r["vision"]["command"]["command"] == "DO_GO_AROUND"
    assert r["outcome"] == "go-around", r["reason"]
