"""OurAirports surface codes → kinds → scenes surfaces; water refused; the scenario's runway class."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenes.markings import runway_markings
from scenes.runway_class import runway_class_of
from sitl.bridges import scenes as bridge
from sitl.config.scenario import Scene, parse_scenario
from sitl.errors import InputError
from sitl.world.model import World, runway_from_ourairports
from sitl.world.surfaces import SURFACE_CODES, SURFACE_KINDS, surface_info


@pytest.mark.parametrize(
    ("code", "kind", "condition"),
    [
        ("ASP", "asphalt", None), ("ASPH-G", "asphalt", "good"), ("asphalt", "asphalt", None),
        ("BIT", "asphalt", None), ("ASPH-P", "asphalt", "poor"), ("ASPH-TURF-P", "asphalt", "poor"),
        ("CON", "concrete", None), ("CONC-G", "concrete", "good"), ("PEM", "concrete", None),
        ("ASPH/ CONC", "asphalt", None), ("CONC-TURF", "concrete", None),
        ("GRS", "grass", None), ("Grass", "grass", None), ("TURF-F", "grass", "fair"),
        ("GRASS / SOD", "grass", None), ("TURF-DIRT", "grass", None), ("GRASSED BROWN CLAY", "grass", None),
        ("GVL", "gravel", None), ("GRVL-P", "gravel", "poor"), ("GRAVEL", "gravel", None), ("PIÇARRA", "gravel", None),
        ("DIRT", "dirt", None), ("EARTH", "dirt", None), ("SAND", "dirt", None), ("DIRT-GRVL-F", "dirt", "fair"),
        ("WATER", "water", None), ("WAT", "water", None), ("WATER-E", "water", "excellent"),
        ("", "asphalt", None), ("UNK", "asphalt", None), ("X", "asphalt", None), ("MATS", "asphalt", None),
    ],
)
def test_surface_code_table(code, kind, condition):
    info = surface_info(code)
    assert (info.kind, info.condition) == (kind, condition)
    assert set(SURFACE_CODES.values()) <= set(SURFACE_KINDS)


def test_unknown_codes_are_marked_unknown():
    assert not surface_info("UNK").known and not surface_info("").known and surface_info("ASPH").known


@pytest.mark.parametrize(
    ("kind", "restyle", "worn", "surface"),
    [
        ("asphalt", "auto", False, "asphalt"), ("asphalt", "auto", True, "asphalt-worn"),
        ("concrete", "auto", True, "concrete-patched"), ("concrete", "worn", False, "concrete-patched"),
        ("grass", "auto", False, "grass"), ("gravel", "auto", False, "gravel"), ("dirt", "worn", False, "dirt"),
        ("grass", "asphalt", False, "asphalt"), ("grass", "grass-edge", False, "grass-edge"),
        ("asphalt", "wet", False, "asphalt"),
    ],
)
def test_scene_surface_from_kind_and_scenario(kind, restyle, worn, surface):
    assert bridge.scene_surface(kind, restyle, worn) == surface


def test_water_runway_is_refused_naming_airport_runway_and_surface(data_dir):
    with pytest.raises(InputError) as err:
        runway_from_ourairports("1C9", "05W", source="water.yaml")
    msg = str(err.value)
    assert msg.startswith("water.yaml: runway: ") and "1C9 05W" in msg and "WATER-G" in msg and "water runway" in msg
    with pytest.raises(ValueError, match="water"):
        bridge.scene_surface("water")


def test_data_surfaces_reach_the_scene(data_dir):
    grass = bridge.airport_for(World(runway_from_ourairports("01WI", "01")), 0).runway
    assert grass.surface == "grass" and runway_markings(grass) == []
    worn = bridge.airport_for(World(runway_from_ourairports("11S", "08")), 0)  # ASPH-P in the data
    assert worn.runway.surface == "asphalt-worn"
    assert bridge.airport_for(World(runway_from_ourairports("KSEA", "16L")), 0).runway.surface == "concrete"  # PEM


def test_egfd_classes_and_the_scenario_override(data_dir):
    world = World(runway_from_ourairports("EGFD", "17"))
    airport = bridge.airport_for(world, 0)
    assert airport.runway.runway_class is None  # auto: scenes infers it
    assert runway_class_of(airport.runway, airport.other_runways) == "precision"  # 2286 m x 46 m, lighted
    assert [runway_class_of(o, (airport.runway,)) for o in airport.other_runways] == ["non-instrument"] * 2  # unlit
    scene = Scene(runway_class="non-instrument", water="off")  # off: EGFD is coastal, this is about its marks
    assert bridge.airport_for(world, 0, scene=scene).runway.runway_class == "non-instrument"
    assert bridge.airport_for(world, 0, runway_class="non-precision").runway.runway_class == "non-precision"
    base = {"airport": "EGFD", "runway": "17"}
    assert parse_scenario({**base, "scene": {"runway_class": "precision"}}).scene.runway_class == "precision"
    assert parse_scenario(base).scene.runway_class == "auto"
    with pytest.raises(InputError) as err:
        parse_scenario({**base, "scene": {"runway_class": "cat-2"}}, "s.yaml")
    assert err.value.field == "scene.runway_class" and "precision" in err.value.message


def test_runways_not_from_the_data_get_the_class_of_their_size():
    from sitl.world.setup import prepare_scenario

    def geo(length_m: float, width_m: float):
        doc = {"runway_geometry": {"threshold_lat_deg": 52.0, "threshold_lon_deg": -4.0, "heading_deg": 170.0,
                                   "length_m": length_m, "width_m": width_m}}
        return prepare_scenario(parse_scenario(doc), Path("geo.yaml"))

    prep = geo(2000.0, 45.0)
    assert prep.world.runway.source == "scenario" and not prep.world.runway.lighted
    assert bridge.landing_runway(prep.world).runway_class == "precision"  # its size, as if lighted
    assert bridge.landing_runway(geo(1200.0, 30.0).world).runway_class == "non-precision"
    assert bridge.landing_runway(geo(600.0, 20.0).world).runway_class == "non-instrument"  # a user's strip
    assert bridge.landing_runway(prep.world, runway_class="non-instrument").runway_class == "non-instrument"
