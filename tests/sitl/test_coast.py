"""``scene.water: auto`` by the coast table: the sea is drawn at an airport whose runways have it
within the grid's reach, with no setting, and the shipped scenarios at coastal airports pin it off."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from sitl.config import paths
from sitl.config.overrides import parse_set
from sitl.config.scenario import Scene, load_scenario, parse_scenario
from sitl.errors import InputError
from sitl.world import coast, terrain
from sitl.world.model import World, runway_from_ourairports
from sitl.world.setup import prepare, prepare_scenario

# The shipped scenarios tests fly or render, and whether their airport has the sea within 12 km.
PINNED = ("default", "flight-only", "paper-base", "circuit", "assets-demo", "cl-belly-4deg", "cl-clear-6deg",
          "cl-crosswind-15kt", "cl-dense-fog", "cl-map-offset-30m", "cl-nose-4deg", "cl-parallel-map-error")


@pytest.mark.parametrize(("icao", "within_km"), [
    ("TNCM", 0.5),  # St Maarten: the beach at the threshold of 10
    ("EGNS", 1.0),  # Isle of Man: the shore by 26's threshold
    ("KSFO", 0.5),  # the bay at the end of 28R
    ("LPMA", 1.0),  # Madeira: the runway on the cliff edge
    ("EGFD", 2.0),  # Llanbedr: the Artro estuary under the approach to 17
])
def test_coastal_airports_are_in_the_table(icao, within_km):
    km = coast.nearest_sea_km(icao)
    assert km is not None and 0.0 <= km <= within_km
    assert coast.nearest_sea_km(icao.lower()) == km


@pytest.mark.parametrize("icao", ["LOWI", "KDEN", "LSZH", "EDDM"])
def test_inland_airports_are_not(icao):
    assert coast.nearest_sea_km(icao) is None


def test_the_table_covers_the_runway_data_and_says_what_it_is():
    t = coast.coast_table()
    assert t.radius_m == 12000.0 and "GSHHG" in t.dataset
    assert t.airports_checked > 10000  # every airport with a placed runway
    assert 1000 < len(t.nearest_sea_km) < t.airports_checked
    assert all(0.0 <= km <= 12.0 for km in t.nearest_sea_km.values())
    assert coast.coast_table_path().stat().st_size < 100_000  # small package data


def test_auto_asks_for_the_sea_at_a_coastal_airport_only():
    tncm = World(runway_from_ourairports("TNCM", "10"))
    lowi = World(runway_from_ourairports("LOWI", "26"))
    km = coast.nearest_sea_km("TNCM")
    assert terrain.auto_sea_km(tncm, Scene()) == km
    assert terrain.auto_sea_km(tncm, Scene(water="off")) is None
    assert terrain.auto_sea_km(tncm, Scene(water="on")) is None  # on needs no table
    assert terrain.auto_sea_km(lowi, Scene()) is None
    assert terrain.ground_for(lowi, Scene()) is None  # inland and flat: no grid, no mask loaded
    assert terrain.ground_for(tncm, Scene(water="off")) is None


def test_auto_looks_as_far_as_the_grid_reaches():
    ksea = World(runway_from_ourairports("KSEA", "16L"))
    km = coast.nearest_sea_km("KSEA")  # Puget Sound, a few km west
    assert km is not None and km > 1.2
    assert terrain.auto_sea_km(ksea, Scene(terrain_radius_m=km * 1000.0 + 100.0)) == km
    assert terrain.auto_sea_km(ksea, Scene(terrain_radius_m=km * 1000.0 - 100.0)) is None


def test_a_runway_not_from_the_data_is_not_looked_up():
    # 52.8 N 4.1 W is on the Cardigan Bay coast, but a runway_geometry's auto is not looked up
    # (the mask would cost 9-16 s per process): flat as before; water: on asks for the sea.
    sc = parse_scenario({"runway_geometry": {"threshold_lat_deg": 52.8, "threshold_lon_deg": -4.1, "heading_deg": 90}})
    prep = prepare_scenario(sc, paths.scenarios_dir() / "inline.yaml")
    assert prep.world.runway.source == "scenario"
    assert terrain.auto_sea_km(prep.world, sc.scene) is None and prep.ground is None


@pytest.mark.parametrize("name", PINNED)
def test_shipped_scenarios_at_coastal_airports_pin_the_sea_off(name):
    sc = load_scenario(name)
    path = paths.scenarios_dir() / f"{name}.yaml"
    coastal = coast.nearest_sea_km(sc.airport) is not None
    assert (sc.scene.water == "off") == coastal  # pinned if and only if the table says coastal
    if coastal:
        assert "off keeps this scenario's reference results" in path.read_text()
        assert prepare(name).ground is None  # flat ground, as their reference results were made


@pytest.mark.parametrize(("text", "want"), [("on", "on"), ("off", "off"), ("yes", "on"), ("no", "off"),
                                            ('"on"', "on"), ("auto", "auto")])
def test_water_on_and_off_are_accepted_bare_from_yaml(tmp_path, text, want):
    # YAML 1.1 reads a bare on/off/yes/no as a boolean: taken as "on"/"off".
    p = tmp_path / "s.yaml"
    p.write_text(f"airport: EGFD\nrunway: '17'\nscene: {{water: {text}, shoulders: {text}}}\n")
    sc = load_scenario(p)
    assert sc.scene.water == want and sc.scene.shoulders == want


@pytest.mark.parametrize(("value", "want"), [("on", "on"), ("off", "off"), ("auto", "auto")])
def test_water_from_set(value, want):
    overrides = parse_set([f"scene.water={value}"])
    assert overrides["scene.water"] in (True, False, "auto")  # what YAML made of it
    assert load_scenario("flight-only", overrides).scene.water == want


def test_other_water_values_are_still_refused(tmp_path):
    for bad in ("1", "sometimes", "null"):
        p = tmp_path / "s.yaml"
        p.write_text(f"airport: EGFD\nrunway: '17'\nscene: {{water: {bad}}}\n")
        with pytest.raises(InputError, match="scene.water"):
            load_scenario(p)


@pytest.mark.slow  # loads the GSHHG mask (9-16 s) unless the grid's answer is in the cache folder
def test_auto_at_a_coastal_airport_builds_a_flat_grid_with_the_sea(tmp_path, monkeypatch):
    monkeypatch.setenv("RUNWAY_SITL_CACHE", str(tmp_path))
    world = World(runway_from_ourairports("TNCM", "10"))
    g = terrain.ground_for(world, Scene(terrain_radius_m=3000))  # not test_water's grid (process cache)
    assert g is not None and g.terrain is not None and g.terrain.water is not None
    assert g.info["nearest_sea_km"] == coast.nearest_sea_km("TNCM") and g.info["water_fraction"] > 0.2
    on = terrain.ground_for(world, Scene(water="on", terrain_radius_m=3000))
    assert np.array_equal(on.terrain.water, g.terrain.water) and np.array_equal(on.terrain.heights_m,
                                                                                g.terrain.heights_m)
    assert float(np.abs(g.terrain.heights_m).max()) > 0.0  # the sea lies at sea level, below the runway


@pytest.mark.slow  # loads the GSHHG mask
@pytest.mark.parametrize("icao", ["TNCM", "EGFD", "KSEA", "LOWI", "KDEN"])
def test_the_table_agrees_with_the_mask(icao):
    sys.path.insert(0, str(paths.RESOURCES.parents[1] / "tools"))
    import vendor_coast_table as v

    from sitl.world.water import sea_mask

    ends = v.airport_ends(v.RUNWAYS)[icao]
    lat, lon, dist = v.airport_samples(ends)
    sea = sea_mask(lat, lon)
    want = round(float(dist[sea].min()) / 1000.0, 1) if sea.any() else None
    assert coast.nearest_sea_km(icao) == want


def test_reference_bank_keys_follow_the_sea():
    from sitl.bridges.references import bank_cache_key

    prep = prepare("flight-only")  # EGFD, pinned off
    pinned = prep.scenario
    auto = pinned.model_copy(update={"scene": Scene()})
    key = bank_cache_key(prep.world, pinned, 10, "surf")
    assert bank_cache_key(prep.world, auto, 10, "surf") != key  # auto draws the sea here: a new bank
    # off on a default scene keeps the default scene's key (the same pictures): banks are not rebuilt
    lowi = World(runway_from_ourairports("LOWI", "26"))
    assert bank_cache_key(lowi, auto, 10, "surf") == bank_cache_key(lowi, pinned, 10, "surf")
