"""The procedural surroundings stand on the ground the airport has: lifted onto hills, never in the sea."""

from __future__ import annotations

import numpy as np
from scene_runways import EGFD_17

from scenes.airport import build_geometry
from scenes.types import Airport, SurfaceId, TerrainGrid


def _grid(height_m: float, water_east_of_m: float | None) -> TerrainGrid:
    e = np.arange(-6000.0, 6001.0, 100.0)
    ee, _ = np.meshgrid(e, e)
    water = None if water_east_of_m is None else ee > water_east_of_m
    return TerrainGrid(np.full(ee.shape, height_m, np.float32), -6000.0, -6000.0, 100.0, water=water)


def _solids(airport: Airport) -> np.ndarray:
    return build_geometry(airport).solids


def test_solids_are_lifted_onto_the_terrain_and_left_out_of_the_water() -> None:
    flat = _solids(Airport("EGFD", EGFD_17, seed=3))
    assert len(flat) > 0 and float(flat[:, 2].min()) == 0.0
    raised = _solids(Airport("EGFD", EGFD_17, seed=3, terrain=_grid(25.0, None)))
    assert raised.shape == flat.shape and np.allclose(raised[:, 2], flat[:, 2] + 25.0)
    # the sea east of the runway's axis (EGFD 17 heads south-south-east from the origin)
    wet = _solids(Airport("EGFD", EGFD_17, seed=3, terrain=_grid(0.0, 200.0)))
    assert 0 < len(wet) < len(flat)
    assert float(wet[:, 0].max()) < 200.0 + 100.0  # nothing stands beyond the coast (one cell of slack)
    assert set(np.unique(wet[:, 9]).astype(int)) <= {int(v) for v in SurfaceId}
