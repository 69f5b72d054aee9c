"""Setting a run up: load and check the scenario and everything it names (the mission file, the
runway), before anything is flown or written. Raises InputError; writes nothing."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from autopilot_stub import mission as ms
from autopilot_stub.autopilot import AutopilotParams
from sitl.config.scenario import Scenario, load_scenario, resolve_scenario_path
from sitl.errors import InputError
from sitl.world import model as wd
from sitl.world.missions import approach_mission, runway_from_mission
from sitl.world.terrain import Ground, ground_for


@dataclass(frozen=True)
class Prepared:
    """A validated scenario with everything it refers to resolved."""

    scenario: Scenario
    source: Path
    world: wd.World
    mission: ms.Mission
    mission_source: str  # "generated" or the file it came from
    start_index: int  # the mission item the autopilot starts on
    on_ground: bool
    ground: Ground | None = None  # the scene's terrain and imagery (None: flat ground)


def prepare(path: str | Path, overrides: dict[str, Any] | None = None) -> Prepared:
    """Load and check a scenario file (or a shipped scenario's name) and everything it names."""
    scenario = load_scenario(path, overrides)
    return prepare_scenario(scenario, resolve_scenario_path(path))


def prepare_scenario(scenario: Scenario, source: Path) -> Prepared:
    """Resolve a validated scenario: its mission (file or generated approach), its runway, and the
    ground its ``scene`` block names (files read now, so a bad one is an input error up front)."""
    prep = _prepare(scenario, source)
    return replace(prep, ground=ground_for(prep.world, scenario.scene, source))


def _prepare(scenario: Scenario, source: Path) -> Prepared:
    _check_sf_model(scenario, source)
    mission_file, mission_path = _mission_file(scenario, source)
    runway = _runway(scenario, source, mission_file, mission_path)
    world = wd.World(runway)
    if mission_file is None:
        return Prepared(scenario, source, world, approach_mission(world, scenario.approach), "generated", 2, False)
    mission = mission_file
    first_nav = next((i for i, it in enumerate(mission.items) if i > 0 and it.is_nav), None)
    if first_nav is None:
        raise InputError(mission_path, "", "the mission has no NAV item after home: nothing to fly")
    on_ground = mission.items[first_nav].command == ms.NAV_TAKEOFF
    start_index = first_nav if on_ground else first_nav + 1
    if not on_ground and start_index >= len(mission):
        raise InputError(mission_path, "", "an airborne start needs at least two NAV items")
    return Prepared(scenario, source, world, mission, mission_path, start_index, on_ground)


def _check_sf_model(scenario: Scenario, source: Path) -> None:
    """The scenario's own forest (``vision.sf_model``), read and checked now: a bad file is an input
    error before anything flies (~3 s for a 2 MB model; nothing when the key is not set)."""
    name = scenario.vision.sf_model
    if name is None:
        return
    path = wd.scenario_relative(name, source)
    if not path.is_file():
        raise InputError(str(source), "vision.sf_model", f"no such model file: {name} (expected a Structured "
                         "Forests model, .yml.gz, as runway-sitl train-edges writes)")
    from vision.sf.model import ModelError, validate_model

    try:
        validate_model(path)
    except (ModelError, OSError) as exc:
        raise InputError(str(path), "vision.sf_model", f"not a usable Structured Forests model: {exc}") from None


def _mission_file(scenario: Scenario, source: Path) -> tuple[ms.Mission | None, str]:
    if not scenario.mission:
        return None, ""
    p = wd.scenario_relative(scenario.mission, source)
    if not p.is_file():
        raise InputError(str(source), "mission", f"no such mission file: {scenario.mission}")
    try:
        return ms.load_mission(p), str(p)
    except ms.MissionError as exc:
        raise InputError(str(p), f"item {exc.index}" if exc.index is not None else "", exc.message) from None


def _runway(scenario: Scenario, source: Path, mission: ms.Mission | None, mission_path: str) -> wd.Runway:
    if scenario.runway_geometry is not None:
        g = scenario.runway_geometry
        return wd.Runway(
            airport=g.name, designator=g.designator, opposite_designator="",
            threshold_lat_deg=g.threshold_lat_deg, threshold_lon_deg=g.threshold_lon_deg,
            elevation_m=g.elevation_m, heading_deg=g.heading_deg, length_m=g.length_m, width_m=g.width_m,
            displaced_threshold_m=g.displaced_threshold_m, source="scenario",
        )
    if scenario.airport is not None and scenario.runway is not None:
        return wd.runway_from_ourairports(scenario.airport, scenario.runway, str(source))
    assert mission is not None  # the schema asks for a runway or a mission
    return _runway_from_mission(mission, scenario, mission_path)


def _runway_from_mission(mission: ms.Mission, scenario: Scenario, path: str) -> wd.Runway:
    try:
        return runway_from_mission(mission, scenario.approach.aim_point_m, name=Path(path).stem.upper())
    except ms.MissionError as exc:
        raise InputError(path, "", exc.message) from None


def autopilot_params(sc: Scenario) -> AutopilotParams:
    a = sc.approach
    return AutopilotParams(
        approach_speed_m_s=a.approach_speed_m_s,
        glideslope_deg=a.glideslope_deg,
        flare_height_m=a.flare_height_m,
        decision_height_m=a.decision_height_m,
        missed_approach_height_m=a.missed_approach_height_m,
        glide_path_from_mission=a.glide_path == "mission",
    )
