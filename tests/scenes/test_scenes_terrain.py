"""Terrain, water and the orthophoto drape: drawn where the geometry puts them, and in the truth."""

from __future__ import annotations

import numpy as np
import pytest
from scene_runways import EGFD_17

from scenes.geometry import approach_pose, camera_pose_from_aircraft, project_points
from scenes.terrain import GROWTH_BEYOND_GRID, graded_axis, terrain_mesh
from scenes.truth import behind_terrain, runway_truth
from scenes.types import Airport, CameraIntrinsics, CameraModel, Orthophoto, TerrainGrid, Weather

INTR = CameraIntrinsics.from_fov(640, 360, 60.0)
RUNWAY_IDS = (2, 3)  # SurfaceId.RUNWAY, MARKING
HALF = 12_000.0
SPACING = 100.0


def _grid_along(height_of_along, spacing: float = SPACING, water_of_along=None) -> TerrainGrid:
    """A grid over ±12 km whose height (and water) depends only on the distance along EGFD 17's axis."""
    e = np.arange(-HALF, HALF + spacing, spacing)
    ee, nn = np.meshgrid(e, e)  # row 0 south
    along = ee * EGFD_17.axis_enu[0] + nn * EGFD_17.axis_enu[1]
    water = None if water_of_along is None else water_of_along(along)
    return TerrainGrid(height_of_along(along).astype(np.float32), -HALF, -HALF, spacing, water=water)


def _ridge(start_m: float, height_m: float, ramp_m: float = 300.0, width_m: float = 600.0):
    def h(along: np.ndarray) -> np.ndarray:
        up = np.clip((along - start_m) / ramp_m, 0, 1)
        down = np.clip((start_m + ramp_m + width_m + ramp_m - along) / ramp_m, 0, 1)
        return height_m * np.minimum(up, down)

    return h


def test_graded_axis_is_dense_in_the_core_and_reaches_the_extent():
    x = graded_axis(-1000.0, 1000.0, 50.0, 1.05, 1.1, -5000.0, 5000.0, 100_000.0)
    assert x[0] == -100_000.0 and x[-1] == 100_000.0 and np.all(np.diff(x) > 0)
    core = x[(x >= -1000) & (x <= 1000)]
    assert np.allclose(np.diff(core), 50.0)
    steps = np.diff(x)
    inside = steps[(x[1:] > 1000) & (x[1:] < 5000)]
    assert np.all(inside[1:] / inside[:-1] < 1.11)  # grows slowly over the grid
    assert steps.max() / steps[x[1:] > 5000].min() > GROWTH_BEYOND_GRID  # and fast beyond it


def test_mesh_follows_the_grid_and_stays_small():
    grid = _grid_along(_ridge(5000.0, 1500.0))
    mesh = terrain_mesh(grid, EGFD_17, 120_000.0)
    v = mesh.vertices[:mesh.grid_vertices]
    assert np.allclose(v[:, 2], grid.height_at(v[:, 0], v[:, 1]), atol=1e-2)
    assert np.abs(v[:, :2]).max() > 100_000.0  # to the ground's extent (the horizon)
    assert np.allclose(np.linalg.norm(v[:, 3:], axis=1), 1.0, atol=1e-4) and np.all(v[:, 5] > 0)
    assert len(mesh.indices) % 3 == 0 and mesh.indices.max() < len(mesh.vertices)
    assert len(v) < 120_000  # the render budget
    # the skirts hang below the grid's edge vertices they copy, at most half as far out as down
    skirts = mesh.vertices[mesh.grid_vertices:]
    parents = mesh.vertices[mesh.skirt_parent]
    assert len(skirts) == len(mesh.skirt_parent) > 0
    assert np.array_equal(skirts[:, 3:], parents[:, 3:])
    down = parents[:, 2] - skirts[:, 2]
    out = np.linalg.norm(skirts[:, :2] - parents[:, :2], axis=1)
    assert np.all(down > 0) and np.all(out <= 0.5 * down + 0.02)  # (float32 at 100 km: cm)
    flat = terrain_mesh(TerrainGrid(np.zeros((3, 3), np.float32), 0.0, 0.0, 10.0), EGFD_17, 120_000.0)
    assert flat.grid_vertices == 4 and flat.ranges[0, 0, 1] == 6  # flat ground: the two triangles of the flat quad


def test_ridge_stands_where_the_geometry_says(renderer):
    grid = _grid_along(_ridge(5000.0, 1500.0))
    airport = Airport("EGFD", EGFD_17, seed=1, terrain=grid)
    pose = approach_pose(EGFD_17, 1000.0, 3.0, pitch_deg=5.0)
    frame = renderer.draw(airport, pose, INTR, Weather(), ids=True)
    top = EGFD_17.to_enu(np.array([5300.0]), np.array([0.0]))[0] + [0.0, 0.0, 1500.0]
    (u, v), = project_points(top[None], pose, INTR)[0]
    col = frame.ids[:, int(round(u))]
    assert 20 < v < INTR.height - 20
    sky_rows = np.flatnonzero(col == 0)
    silhouette = sky_rows.max() + 0.5  # the ridge's top edge: the last sky row above it
    assert abs(silhouette - v) <= 4.0, f"ridge top at row {silhouette}, geometry says {v:.1f}"
    assert np.all(col[int(v) + 4: int(v) + 40] == 14)  # TERRAIN below the crest
    assert np.all(col[: int(v) - 4] == 0)


def test_runway_behind_a_ridge_is_hidden_in_truth_and_image(renderer):
    pose = approach_pose(EGFD_17, 3000.0, 3.0)
    flat = runway_truth(EGFD_17, pose, INTR)
    hiding = _grid_along(_ridge(-1800.0, 400.0, ramp_m=200.0, width_m=200.0))
    hidden = runway_truth(EGFD_17, pose, INTR, terrain=hiding)
    assert flat.visible_fraction == 1.0
    assert hidden.visible_fraction == 0.0 and hidden.terrain_hidden_fraction == 1.0
    # a lower ridge hides the near part of the runway only
    low = _grid_along(_ridge(-1800.0, 90.0, ramp_m=200.0, width_m=200.0), spacing=25.0)  # hides ~750 m
    part = runway_truth(EGFD_17, pose, INTR, terrain=low)
    assert part.visible_fraction == pytest.approx(1 - 750 / EGFD_17.landing_distance_available_m, abs=0.05)
    counts = []
    for grid in (None, low, hiding):
        airport = Airport("EGFD", EGFD_17, seed=1, terrain=grid)
        ids = renderer.draw(airport, pose, INTR, Weather(), ids=True).ids
        counts.append(int(np.isin(ids, RUNWAY_IDS).sum()))
        if grid is low:  # the image agrees with the truth along the centreline
            s = np.arange(50.0, 2150.0, 25.0)
            pts = EGFD_17.to_enu(s, np.zeros_like(s))
            uv = np.round(project_points(pts, pose, INTR)[0]).astype(int)
            seen = np.isin(ids[uv[:, 1], uv[:, 0]], RUNWAY_IDS)
            assert np.mean(seen == ~behind_terrain(pts, pose.position, low)) > 0.9
            assert 0 < seen.sum() < len(s)
    assert counts[0] > 50 and counts[2] == 0 and 0 < counts[1] < counts[0]


def test_behind_terrain_sight_lines():
    grid = TerrainGrid(np.array([[0, 0, 50, 0], [0, 0, 50, 0]], np.float32), 0.0, 0.0, 100.0)
    eye = np.array([0.0, 50.0, 20.0])
    pts = np.array([[300.0, 50.0, 0.0], [300.0, 50.0, 80.0], [100.0, 50.0, 0.0]])
    assert behind_terrain(pts, eye, grid).tolist() == [True, False, False]


def test_water_cells_render_as_water_with_a_smooth_coast(renderer):
    grid = _grid_along(lambda a: np.zeros_like(a), spacing=50.0, water_of_along=lambda a: a < -1000.0)
    airport = Airport("EGFD", EGFD_17, seed=1, terrain=grid)
    coast = EGFD_17.to_enu(np.array([-1000.0]), np.array([0.0]))[0]
    pose = camera_pose_from_aircraft(coast + [0.0, 0.0, 1200.0], EGFD_17.heading_deg, -85.0, 0.0)  # looking down
    frame = renderer.draw(airport, pose, INTR, Weather(), ids=True)
    pts = EGFD_17.to_enu(np.array([-1150.0, -850.0]), np.array([0.0, 100.0]))
    uv, _ = project_points(pts, pose, INTR)
    (uw, vw), (ul, vl) = np.round(uv).astype(int)
    assert frame.ids[vw, uw] == 13 and frame.ids[vl, ul] == 1  # WATER, GRASS (flat at the runway's level)
    assert 0.2 < np.mean(frame.ids == 13) < 0.8
    # the coastline, a straight line slanting across the grid, is not the grid's staircase: the
    # water's edge, each pixel ray met with the ground, stays within a quarter cell of it (the bare
    # bilinear contour of the mask strays up to half a cell: 22 m here)
    errors = []
    rays = np.linalg.inv(INTR.K)
    for u in range(0, INTR.width, 8):  # the coast runs across the image: look down the columns
        col = frame.ids[:, u]
        for v in np.flatnonzero((col[:-1] == 13) & (col[1:] == 1) | (col[:-1] == 1) & (col[1:] == 13)):
            ray = pose.R @ (rays @ np.array([u, v + 0.5, 1.0]))
            p = pose.position - ray * pose.position[2] / ray[2]
            errors.append(float(p[:2] @ EGFD_17.axis_enu[:2]) + 1000.0)
    assert len(errors) > 10
    assert np.max(np.abs(errors)) < 0.25 * 50.0, f"coast up to {np.max(np.abs(errors)):.1f} m off the line"


def _photo(runway_rgb: tuple[int, int, int] = (90, 90, 90)) -> Orthophoto:
    """A 2 × 2 km photo at 4 m: green, a red 80 m square centred at ENU (300, 400), EGFD 17's
    runway painted ``runway_rgb``."""
    res, e0, n0 = 4.0, -1000.0, -1000.0
    x = e0 + (np.arange(500) + 0.5) * res
    y = n0 + 2000.0 - (np.arange(500) + 0.5) * res  # row 0 north
    xx, yy = np.meshgrid(x, y)
    img = np.zeros((500, 500, 3), np.uint8)
    img[:] = (60, 110, 50)
    along = xx * EGFD_17.axis_enu[0] + yy * EGFD_17.axis_enu[1]
    across = xx * EGFD_17.right_enu[0] + yy * EGFD_17.right_enu[1]
    img[(np.abs(across) < 30) & (along > -100) & (along < 900)] = runway_rgb
    img[(np.abs(xx - 300) < 40) & (np.abs(yy - 400) < 40)] = (230, 20, 20)
    return Orthophoto(img, e0, n0, e0 + 2000.0, n0 + 2000.0)


def test_orthophoto_appears_at_the_projected_place(renderer):
    airport = Airport("EGFD", EGFD_17, seed=1, imagery=_photo())
    # looking down at the square from 800 m up, 300 m to its west
    pose = camera_pose_from_aircraft(np.array([0.0, 400.0, 800.0]), 90.0, -70.0, 0.0)
    frame = renderer.draw(airport, pose, INTR, Weather(), ids=True)
    square = np.array([[300.0, 400.0, 0.0], [300.0 + 100.0, 400.0, 0.0], [300.0, 400.0 + 100.0, 0.0]])
    uv, _ = project_points(square, pose, INTR)
    (u, v), (u_off, v_off), (u_off2, v_off2) = np.round(uv).astype(int)
    r, g, b = frame.rgb[v, u].astype(int)
    assert r > 2 * g and r > 2 * b, f"the red square should be at ({u}, {v}), found {frame.rgb[v, u]}"
    for uu, vv in ((u_off, v_off), (u_off2, v_off2)):  # 100 m east and north: green field
        r, g, b = frame.rgb[vv, uu].astype(int)
        assert g > r
    assert frame.ids[v, u] == 1


def test_runway_paint_over_the_photo_unless_the_photo_shows_the_runway(renderer):
    photo = _photo(runway_rgb=(200, 40, 200))  # a magenta runway in the photo
    pose = approach_pose(EGFD_17, 600.0, 6.0, pitch_deg=-20.0)
    centre = EGFD_17.to_enu(np.array([300.0]), np.array([8.0]))  # clear of the centreline paint
    (u, v), = np.round(project_points(centre, pose, INTR)[0]).astype(int)
    drawn = renderer.draw(Airport("EGFD", EGFD_17, seed=1, imagery=photo), pose, INTR, Weather(), ids=True)
    shown = renderer.draw(Airport("EGFD", EGFD_17, seed=1, imagery=photo, imagery_runways=True), pose, INTR,
                          Weather(), ids=True)
    r, g, b = drawn.rgb[v, u].astype(int)
    assert abs(r - g) < 25  # the runway's own grey asphalt over the photo
    r, g, b = shown.rgb[v, u].astype(int)
    assert r > g + 40 and b > g + 40  # the photo's magenta
    assert drawn.ids[v, u] in RUNWAY_IDS and shown.ids[v, u] in RUNWAY_IDS  # truth from the data either way


@pytest.mark.parametrize("model", [CameraModel(), CameraModel(mount="nose", msaa_samples=2)])
def test_flat_terrain_draws_as_the_flat_ground(renderer, model):
    pose = approach_pose(EGFD_17, 2000.0, 3.0)
    flat = renderer.draw(Airport("EGFD", EGFD_17, seed=1), pose, INTR, Weather(), model, ids=True)
    grid = TerrainGrid(np.zeros((4, 4), np.float32), -500.0, -500.0, 300.0)
    on_mesh = renderer.draw(Airport("EGFD", EGFD_17, seed=1, terrain=grid), pose, INTR, Weather(), model, ids=True)
    assert np.mean(flat.ids == on_mesh.ids) > 0.999
    assert np.abs(flat.rgb.astype(int) - on_mesh.rgb.astype(int)).mean() < 1.0


def test_terrain_frames_are_deterministic(renderer):
    grid = _grid_along(_ridge(3000.0, 800.0), water_of_along=lambda a: a < -1500.0)
    airport = Airport("EGFD", EGFD_17, seed=1, terrain=grid)
    pose = approach_pose(EGFD_17, 2500.0, 3.0)
    a, b = (renderer.draw(airport, pose, INTR, Weather(), ids=True, depth=True) for _ in range(2))
    assert a.rgb.tobytes() == b.rgb.tobytes() and a.ids.tobytes() == b.ids.tobytes()
    assert a.depth.tobytes() == b.depth.tobytes()
    assert {13, 14} <= set(np.unique(a.ids).tolist())  # water and terrain both in the picture


def test_blocks_tell_open_sea_from_coast_and_the_sea_reaches_past_the_grid():
    from scenes.terrain import _block_water

    mask = np.zeros((10, 10), np.uint8)
    mask[:, 5:] = 255  # water east of the middle, texels 100 m apart from (0, 0)
    water_map = (-50.0, -50.0, 1.0 / 1000.0, 1.0 / 1000.0)
    blocks = np.array([
        [0, 0, 700.0, 200.0, 0.0, 900.0, 600.0, 0.0],       # inside the water
        [0, 0, 100.0, 200.0, 0.0, 600.0, 600.0, 0.0],       # across the coast
        [0, 0, 0.0, 0.0, 0.0, 200.0, 300.0, 0.0],           # dry land
        [0, 0, 5000.0, 5000.0, 0.0, 9000.0, 9000.0, 0.0],   # beyond the mask, past its wet edge
        [0, 0, -9000.0, 2000.0, 0.0, -5000.0, 4000.0, 0.0],  # beyond the mask, past its dry edge
    ])
    wet, sea = _block_water(blocks, mask, water_map)
    assert wet.tolist() == [True, True, False, True, False]
    assert sea.tolist() == [True, False, False, True, False]


def test_open_sea_blocks_skip_the_land_code_and_draw_the_same_picture(renderer):
    grid = _grid_along(lambda a: np.where(a < -1500.0, -3.0, 0.0), spacing=50.0, water_of_along=lambda a: a < -1500.0)
    airport = Airport("EGFD", EGFD_17, seed=1, terrain=grid)
    pose = approach_pose(EGFD_17, 6000.0, 3.0)  # over the sea, the coast 1.5 km before the threshold
    frame = renderer.draw(airport, pose, INTR, Weather(), ids=True)
    t = renderer._airport(airport).terrain
    assert t.sea_blocks.sum() > 10 and np.any(t.water_blocks & ~t.sea_blocks)  # open sea and the coast
    sea = t.sea_blocks
    try:
        t.sea_blocks = None  # every water block by the program that asks the mask per pixel
        plain = renderer.draw(airport, pose, INTR, Weather(), ids=True)
    finally:
        t.sea_blocks = sea
    assert np.mean(frame.ids == 13) > 0.2
    assert np.array_equal(frame.rgb, plain.rgb) and np.array_equal(frame.ids, plain.ids)
