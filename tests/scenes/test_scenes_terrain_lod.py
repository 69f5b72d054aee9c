"""The terrain's levels of detail: each block as coarse as its relief, shading and haze allow,
no cracks between blocks drawn apart, and the picture that of the full mesh."""

from __future__ import annotations

import numpy as np
import pytest
from scene_runways import EGFD_17

from scenes import terrain
from scenes import terrain_lod as lod
from scenes.geometry import approach_pose, camera_from_world, gl_projection
from scenes.types import Airport, CameraIntrinsics, TerrainGrid, Weather

INTR = CameraIntrinsics.from_fov(640, 360, 60.0)
HALF = 12_000.0
SPACING = 100.0
FOCAL = INTR.fx


def _grid(height_of) -> TerrainGrid:
    """A grid over ±12 km whose heights are ``height_of(along, across)`` in EGFD 17's frame."""
    e = np.arange(-HALF, HALF + SPACING, SPACING)
    ee, nn = np.meshgrid(e, e)
    along = ee * EGFD_17.axis_enu[0] + nn * EGFD_17.axis_enu[1]
    across = ee * EGFD_17.right_enu[0] + nn * EGFD_17.right_enu[1]
    return TerrainGrid(height_of(along, across).astype(np.float32), -HALF, -HALF, SPACING)


def _walls(along, across):
    """A valley running along the runway: flat within 2.5 km of the axis, walls rising 800 m
    over the next 3 km, the same all along."""
    t = np.clip((np.abs(across) - 2500.0) / 3000.0, 0.0, 1.0)
    return 800.0 * t * t * (3 - 2 * t)


def _bumps(along, across):
    """The same valley with hills on its walls that change along it too (700 m wavelength)."""
    t = np.clip((np.abs(across) - 2500.0) / 3000.0, 0.0, 1.0)
    return _walls(along, across) + 60.0 * t * (np.sin(along / 110.0) * np.cos(across / 130.0) + 1.0)


def _island() -> TerrainGrid:
    """An island 2.5 km round the runway, flat at its level but for a 150 m hill, in a sea 3 m
    below it (the approach comes in over the water, where the mesh's rows fan out)."""
    e = np.arange(-HALF, HALF + SPACING, SPACING)
    ee, nn = np.meshgrid(e, e)
    c = EGFD_17.to_enu(np.array(EGFD_17.length_m / 2), np.array(0.0))
    r = np.hypot(ee - c[0], nn - c[1])
    hill = 150.0 * np.exp(-(np.hypot(ee - c[0] - 1200.0, nn - c[1]) / 500.0) ** 2)
    land = r < 2500.0
    return TerrainGrid(np.where(land, hill, -3.0).astype(np.float32), -HALF, -HALF, SPACING, water=~land)


def _mesh(height_of, half: float = 40_000.0) -> lod.TerrainMesh:
    return terrain.terrain_mesh(_grid(height_of), EGFD_17, half)


def _level(mesh: lod.TerrainMesh, b: int, level: np.ndarray) -> tuple[int, int]:
    return lod.LEVELS[int(level[b])]


def _block_vertices(mesh: lod.TerrainMesh, b: int) -> np.ndarray:
    a0, a1, r0, r1 = mesh.spans[b]
    return mesh.vertices[(np.arange(a0, a1 + 1)[:, None] * mesh.shape[1] + np.arange(r0, r1 + 1)).ravel()]


def _flat_blocks(mesh: lod.TerrainMesh) -> np.ndarray:
    return np.array([np.all(np.abs(_block_vertices(mesh, b)[:, 2]) < 1e-6) for b in range(len(mesh.spans))])


def _inside_grid(mesh: lod.TerrainMesh) -> np.ndarray:
    return np.array([np.all(np.abs(_block_vertices(mesh, b)[:, :2]) < HALF) for b in range(len(mesh.spans))])


def test_a_slope_along_the_axis_is_fitted_exactly_at_every_level():
    mesh = _mesh(lambda along, across: 0.05 * along + 0.0 * across)
    inside = _inside_grid(mesh)  # (beyond the grid the height is its edge value: no plane)
    assert inside.sum() > 10
    assert mesh.position_error[:, inside].max() < 1e-2  # metres: every level is the same plane
    bumpy = _mesh(_bumps)
    assert np.all(bumpy.position_error[0] == 0.0)  # level (1, 1) is the grid itself
    assert bumpy.position_error[1:].max() > 10.0


def test_flat_ground_takes_the_coarsest_level_and_walls_lose_only_their_along_lines():
    mesh = _mesh(_walls)
    eye = approach_pose(EGFD_17, 3000.0, 3.0).position
    level = lod.choose_levels(mesh, eye, FOCAL, 1e-4)
    flat = _flat_blocks(mesh)
    assert flat.sum() >= 4
    assert all(_level(mesh, b, level) == (16, 16) for b in np.flatnonzero(flat))
    # blocks on the walls in the mesh's core (its along lines are not fanned out there): losing
    # along lines moves their ground by under the pixel bound, losing across lines would not
    d = np.maximum(lod.block_distance(mesh.blocks, eye), 1.0)
    bound = lod.LOD_PIXELS * d / FOCAL
    along_only = lod.LEVELS.index((16, 1))
    across_too = lod.LEVELS.index((1, 2))
    walls = np.flatnonzero((mesh.position_error[along_only] <= bound) & (mesh.position_error[across_too] > bound)
                           & ~mesh.mixed)
    assert len(walls) >= 3
    assert all(_level(mesh, b, level) == (16, 1) for b in walls)


def test_every_chosen_level_keeps_its_position_error_under_the_pixel_bound():
    mesh = _mesh(_bumps)
    for dist in (500.0, 3000.0, 9000.0):
        eye = approach_pose(EGFD_17, dist, 3.0).position
        level = lod.choose_levels(mesh, eye, FOCAL, 1e-4)
        d = np.maximum(lod.block_distance(mesh.blocks, eye), 1.0)
        err_px = mesh.position_error[level, np.arange(len(level))] * FOCAL / d
        assert np.all(err_px <= lod.LOD_PIXELS + 1e-9)
        assert np.any(level > 0)  # and some blocks are coarser than the grid
        near = d < 600.0
        assert np.all(level[near & ~_flat_blocks(mesh)] == 0)  # hills close by keep every line


def test_a_shadow_edge_on_flat_ground_keeps_its_lines():
    # flat ground (a 1 m knoll in a far corner makes it a graded mesh rather than the flat quad)
    mesh = _mesh(lambda along, across: 1.0 * ((along > 9_000.0) & (across > 5_000.0)))
    # a shadow whose edge crosses the flat ground across the runway, 1 km past its threshold
    g = mesh.vertices[:mesh.grid_vertices]
    beyond = lambda v: v[:, :2] @ EGFD_17.axis_enu[:2] > 1000.0  # noqa: E731
    seen = beyond(g).astype(np.float64)
    sun = np.array([0.6, 0.0, 0.8])
    shade = lod.shading_error(mesh, seen, sun)
    eye = approach_pose(EGFD_17, 3000.0, 3.0).position
    plain = lod.choose_levels(mesh, eye, FOCAL, 1e-4)
    shaded = lod.choose_levels(mesh, eye, FOCAL, 1e-4, shade)
    crossed = np.array([np.ptp(beyond(_block_vertices(mesh, b)).astype(int)) > 0
                        for b in range(len(mesh.spans))])  # blocks the shadow's edge crosses
    close = crossed & (lod.block_distance(mesh.blocks, eye) < 8000.0)  # (far away the haze hides it)
    assert close.sum() >= 3
    assert np.all(lod._SCORE[shaded[close]] < lod._SCORE[plain[close]])
    assert np.all(shaded[~crossed] == plain[~crossed])


def test_the_vertex_haze_bound_holds_near_and_far_from_the_eye():
    """Linear blends of exp(-beta r) along segments of length <= s whose nearest point is d from
    the eye err by at most T(d) beta (beta + 1/d) s^2 / 8 (what ``vertex_fog_ok`` tests); the
    bound without the range's own bend, T (beta s)^2 / 8, fails near the eye."""
    rng = np.random.default_rng(3)
    worst_ratio, old_fails = 0.0, 0
    for beta in (1e-4, 2.5e-3):
        for _ in range(400):
            p0 = rng.uniform(-3000, 3000, 3)
            p1 = p0 + rng.normal(size=3) * rng.uniform(50, 2000)
            t = np.linspace(0.0, 1.0, 401)[:, None]
            r = np.linalg.norm(p0 + t * (p1 - p0), axis=1)
            true = np.exp(-beta * r)
            blend = (1 - t[:, 0]) * true[0] + t[:, 0] * true[-1]
            err = np.abs(blend - true).max()
            d, s = r.min(), np.linalg.norm(p1 - p0)
            bound = np.exp(-beta * d) * beta * (beta + 1.0 / d) * s * s / 8.0
            worst_ratio = max(worst_ratio, err / bound)
            old_fails += err > np.exp(-beta * d) * (beta * s) ** 2 / 8.0 + 1e-12
    assert worst_ratio <= 1.0 + 1e-6
    assert old_fails > 0


def _ranges_cover(ranges: list[tuple[int, int]]) -> np.ndarray:
    return np.concatenate([np.arange(f, f + c) for f, c in ranges]) if ranges else np.zeros(0, int)


def test_the_plan_draws_each_visible_block_once_and_skirts_every_seam_between_calls():
    mesh = _mesh(_bumps)
    pose = approach_pose(EGFD_17, 3000.0, 3.0)
    eye = pose.position
    level = lod.choose_levels(mesh, eye, FOCAL, 1e-4)
    seen = terrain.in_view(terrain.box_corners(mesh.blocks), gl_projection(INTR) @ camera_from_world(pose))
    group = np.where(seen, (lod.block_distance(mesh.blocks, eye) < 2000.0) * 4, -1)
    plan = lod.plan_draws(mesh, level, group)
    assert list(plan)[0] == 4  # the near group first
    drawn = np.concatenate([_ranges_cover(part) for parts in plan.values() for part in parts])
    assert len(drawn) == len(np.unique(drawn))  # nothing drawn twice
    k = np.arange(len(level))
    first, count = mesh.ranges[level, k, 0], mesh.ranges[level, k, 1]
    surface_end = mesh.ranges[:, :, 0].max() + mesh.ranges[:, :, 1].max()
    surf = drawn[drawn < surface_end]
    expect = np.concatenate([np.arange(first[b], first[b] + count[b]) for b in np.flatnonzero(seen)])
    assert np.array_equal(np.sort(surf), np.sort(expect))
    # wherever two drawn neighbours keep different vertices of their edge: a deep skirt on both sides
    ka, kr = lod._KA[level], lod._KR[level]
    step = np.column_stack([kr, kr, ka, ka])
    drawn_set = set(drawn.tolist())
    n_deep = n_shallow = 0
    for b in np.flatnonzero(seen):
        for e, nb in enumerate(mesh.neighbours[b]):
            if nb < 0 or not seen[nb]:
                continue
            if step[b, e] != step[nb, [1, 0, 3, 2][e]]:
                f, c = mesh.skirt_ranges[lod.DEEP, step[b, e], b, e]
                assert c > 0 and f in drawn_set and f + c - 1 in drawn_set
                n_deep += 1
            elif group[b] != group[nb]:  # the same vertices, drawn in two calls: the shallow skirt
                f, c = mesh.skirt_ranges[lod.SHALLOW, step[b, e], b, e]
                assert c > 0 and f in drawn_set and f + c - 1 in drawn_set
                n_shallow += 1
    assert n_deep > 0 and n_shallow > 0


# -- rendered -----------------------------------------------------------------------------------
def _holes(ids: np.ndarray) -> int:
    """Sky pixels with ground above them in the same column: cracks in the ground."""
    sky = ids == 0
    ground_above = np.maximum.accumulate(~sky, axis=0)
    return int((sky[1:] & ground_above[:-1]).sum())


@pytest.mark.parametrize("ground, dist, glide, pitch, weather", [
    ("valley", 800.0, 3.0, None, Weather()), ("valley", 3000.0, 3.0, None, Weather()),
    ("valley", 7000.0, 8.0, None, Weather()), ("valley", 3000.0, 3.0, None, Weather(visibility_m=1200.0)),
    ("valley", 3000.0, 3.0, None, Weather(sun_elevation_deg=8.0, sun_azimuth_deg=80.0)),
    ("island", 5000.0, 3.5, -3.0, Weather(sun_elevation_deg=18.0, sun_azimuth_deg=230.0)),
    ("island", 9000.0, 3.0, -2.0, Weather()),
])
def test_the_levels_leave_no_crack_and_draw_the_full_meshs_picture(renderer, monkeypatch, ground, dist, glide, pitch,
                                                                   weather):
    airport = Airport("EGFD", EGFD_17, seed=1, terrain=_grid(_bumps) if ground == "valley" else _island())
    pose = approach_pose(EGFD_17, dist, glide, pitch_deg=pitch)
    counted: list[int] = []
    plan = lod.plan_draws

    def counting_plan(mesh, level, group):
        out = plan(mesh, level, group)
        counted.append(sum(c for parts in out.values() for part in parts for _, c in part))
        return out

    monkeypatch.setattr(terrain, "plan_draws", counting_plan)
    frame = renderer.draw(airport, pose, INTR, weather, ids=True)
    choose = terrain.choose_levels
    monkeypatch.setattr(terrain, "choose_levels", lambda mesh, *a, **k: np.zeros(len(mesh.blocks), np.int64))
    full = renderer.draw(airport, pose, INTR, weather, ids=True)
    monkeypatch.setattr(terrain, "choose_levels", choose)
    assert _holes(frame.ids) == 0 and _holes(full.ids) == 0
    assert np.mean(frame.ids != full.ids) < 0.003
    diff = np.abs(frame.rgb.astype(int) - full.rgb.astype(int)).max(axis=2)
    assert diff.mean() < 0.2 and np.percentile(diff, 99.5) <= 2
    assert counted[0] < 0.95 * counted[1]  # and with fewer triangles, skirts counted
