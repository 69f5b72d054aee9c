"""The terrain's own shadows: how much of the sun's disc each mesh vertex sees over the ground.

A ray is marched from each vertex towards the sun's azimuth over ``TerrainGrid.height_at``, and
the highest elevation angle of the ground along it (the vertex's horizon towards the sun) is
compared with the sun's elevation; over the disc's width (0.53°) the sun sets gradually, which
gives the penumbra. Steps start at the grid's spacing and grow with the distance (``STEP_GROWTH``),
so a far ridge is sampled at the same angular resolution as a near one; a ray ends where it
passes above the highest ground.

The factor is per vertex (the mesh's cells are 30-250 m near the airfield): shadow edges are as
sharp as the mesh, not the pixel, and cost nothing per frame. It is computed once per sun
direction (a run's sun does not move) and multiplies the sun's light in ``terrain.TERRAIN_VS``.
The flat layers (runways, taxiways) are not shadowed by the terrain.
"""

from __future__ import annotations

import math

import numpy as np

from scenes.types import TerrainGrid

SUN_DISC_DEG = 0.53
STEP_GROWTH = 0.02  # the march's step: the grid's spacing, or 2 % of the distance travelled
MAX_REACH_M = 60_000.0


def sun_visibility(grid: TerrainGrid, points: np.ndarray, sun_dir: np.ndarray) -> np.ndarray:
    """(N,) float32 in [0, 1]: the share of the sun's disc each ENU point (N, 3) sees over the
    ground of ``grid`` (1 in the open, 0 in a ridge's shadow). All ones when the grid is flat or
    the sun is below the horizon (the sun's light is then zero anyway)."""
    points = np.asarray(points, np.float64)
    out = np.ones(len(points), np.float32)
    sun = np.asarray(sun_dir, np.float64)
    sun = sun / np.linalg.norm(sun)
    heights = np.asarray(grid.heights_m)
    top = float(heights.max())
    if top == float(heights.min()) or sun[2] <= 0.0 or not len(points):
        return out
    elev = math.asin(min(1.0, sun[2]))
    half = math.radians(SUN_DISC_DEG) / 2
    if math.hypot(sun[0], sun[1]) < 1e-9:  # the sun overhead: nothing casts a shadow
        return out
    towards = sun[:2] / math.hypot(sun[0], sun[1])
    clear_tan = math.tan(min(elev + half, math.radians(89.0)))
    best = np.full(len(points), -np.inf)  # tan of the highest ground angle seen so far
    active = np.flatnonzero(points[:, 2] < top)  # points above every hill see the sun
    t = grid.spacing_m
    while len(active) and t <= MAX_REACH_M:
        p = points[active]
        q = p[:, :2] + t * towards
        rise = (grid.height_at(q[:, 0], q[:, 1]) - p[:, 2]) / t
        best[active] = np.maximum(best[active], rise)
        # beyond the height where the disc's upper edge clears the highest ground nothing can shade
        active = active[p[:, 2] + t * clear_tan <= top]
        t += max(grid.spacing_m, STEP_GROWTH * t)
    horizon = np.arctan(best)
    seen = np.clip((elev - horizon) / (2 * half) + 0.5, 0.0, 1.0)
    return np.where(np.isfinite(best), seen, 1.0).astype(np.float32)
