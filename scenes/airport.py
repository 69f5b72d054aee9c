"""The airport as plain geometry arrays: flat quads, solid boxes and light points.

The thin assembler of ``scenes.furniture`` (shoulders, pads, turn pads, end safety areas),
``scenes.surroundings`` (taxiways, aprons, buildings, land use, by airport size) and
``scenes.lights`` (the aeronautical ground lights of every lighted runway). Everything
procedural is seeded by ``Airport.seed``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.furniture import (  # re-exported: the renderer and tests use them from here
    ASPHALT_ALBEDO,
    CONCRETE_ALBEDO,
    FlatQuad,
    runway_albedo,
    runway_furniture,
    runway_quad,
)
from scenes.lights import runway_lights
from scenes.surroundings import airport_size, surroundings
from scenes.types import Airport, TerrainGrid

__all__ = ["ASPHALT_ALBEDO", "CONCRETE_ALBEDO", "AirportGeometry", "FlatQuad", "airport_size", "build_geometry",
           "runway_albedo", "runway_lights", "runway_quad"]


@dataclass(frozen=True)
class AirportGeometry:
    pavements: list[FlatQuad]  # graded ground, taxiways, aprons, shoulders, pads: drawn before the runways
    solids: np.ndarray  # (N, 10) float32 triangles: pos3, normal3, albedo3, id
    lights: np.ndarray  # (M, 11) float32: pos3, rgb3, dir3, kind, papi_deg


def build_geometry(airport: Airport) -> AirportGeometry:
    """All non-runway geometry and the lights of every runway (seeded, deterministic).

    Painter's order of the flat quads: the surroundings (taxiways, aprons, roads), then each
    runway's furniture (end safety areas, shoulders, turn pads, pads and their chevrons), so that
    the furniture lies over a taxiway connector it meets; the runways themselves come after."""
    rng = np.random.default_rng(airport.seed)
    around = surroundings(airport, rng)
    runways = (airport.runway, *airport.other_runways)
    pavements = list(around.pavements)
    heavy = airport_size(airport) == "large" if airport.shoulders is None else airport.shoulders
    for i, rwy in enumerate(runways):
        pavements += runway_furniture(rwy, around.served_ends.get(i, (True, True)), heavy)
    lights = [runway_lights(r) for r in runways] if airport.lamps else []
    solids = _on_the_ground(around.solids, airport.terrain) if airport.terrain is not None else around.solids
    solid = np.concatenate(solids) if solids else np.zeros((0, 10), np.float32)
    lamp_rows = np.concatenate(lights) if lights else np.zeros((0, 11), np.float32)
    return AirportGeometry(pavements, solid, lamp_rows)


def _on_the_ground(solids: list[np.ndarray], terrain: TerrainGrid) -> list[np.ndarray]:
    """The procedural solids (buildings, trees, parked aircraft) stood on the terrain: each lifted to
    the ground height under its footprint's centre, and left out where that centre is water (no
    hangar in the lagoon). The surroundings are laid out on flat ground; this keeps them on it."""
    water = None if terrain.water is None else np.asarray(terrain.water)
    out = []
    for rows in solids:
        e, n = (float(v) for v in rows[:, :2].mean(axis=0))
        if water is not None:
            j = int(round((e - terrain.east_min_m) / terrain.spacing_m))
            i = int(round((n - terrain.north_min_m) / terrain.spacing_m))
            if 0 <= i < water.shape[0] and 0 <= j < water.shape[1] and water[i, j]:
                continue
        lifted = rows.copy()
        lifted[:, 2] += np.float32(terrain.height_at(e, n))
        out.append(lifted)
    return out
