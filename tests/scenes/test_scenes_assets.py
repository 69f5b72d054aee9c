"""Mesh assets (OBJ, glTF/GLB) loaded with trimesh and drawn by the real EGL renderer."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scene_runways import EGHF_05

from scenes.assets import Asset, AssetError, asset_solid_rows, asset_vertices_enu, load_asset
from scenes.geometry import approach_pose, project_points
from scenes.types import Airport, CameraIntrinsics, CameraModel, SurfaceId, Weather
from sitl.bridges import scenes as bridge
from sitl.config.scenario import SCENARIO_DIR, load_scenario, parse_scenario
from sitl.errors import InputError
from sitl.world.model import Runway, World

RED = (200, 30, 30)
BLUE = (30, 60, 210)


def _srgb_to_linear(c: float) -> float:
    c = c / 255.0
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def _box(size, rgb) -> trimesh.Trimesh:
    """A z-up trimesh box standing on z = 0, turned +Y up (the asset convention), coloured."""
    m = trimesh.creation.box(size)
    m.apply_translation([0, 0, size[2] / 2])
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    m.visual.face_colors = [*rgb, 255]
    return m


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("assets")
    out = {}
    out["obj"] = d / "red_box.obj"
    _box((20.0, 20.0, 16.0), RED).export(out["obj"])  # vertex colours in the OBJ
    # a GLB scene: two nodes with their own transforms, one mesh coloured by a PBR material only
    plain = trimesh.creation.box((4.0, 2.0, 6.0))
    plain.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(baseColorFactor=[*BLUE, 255])
    )
    scene = trimesh.Scene()
    scene.add_geometry(plain, node_name="a", transform=trimesh.transformations.translation_matrix([10, 0, 0]))
    scene.add_geometry(
        _box((2.0, 2.0, 2.0), RED), node_name="b", transform=trimesh.transformations.translation_matrix([0, 5, 0])
    )
    out["glb"] = d / "scene.glb"
    scene.export(out["glb"])
    out["wall"] = d / "wall.obj"
    _box((80.0, 4.0, 40.0), BLUE).export(out["wall"])
    out["corrupt"] = d / "corrupt.glb"
    out["corrupt"].write_bytes(b"glTF\x02\x00\x00\x00garbage that is not a binary glTF at all" * 4)
    out["empty"] = d / "empty.obj"
    out["empty"].write_text("# no geometry here\no empty\n")
    return out


# loading ------------------------------------------------------------------------------------


def test_obj_loads_with_its_vertex_colours(files):
    mesh = load_asset(files["obj"])
    assert mesh.n_triangles == 12
    np.testing.assert_allclose(mesh.bounds, [[-10, 0, -10], [10, 16, 10]], atol=1e-6)  # +Y up, base at 0
    np.testing.assert_allclose(
        mesh.colours, np.tile([_srgb_to_linear(c) for c in RED], (len(mesh.vertices), 1)), atol=2e-3
    )
    assert not mesh.vertices.flags.writeable  # shared by the cache


def test_glb_scene_is_concatenated_with_node_transforms_and_material_colour(files):
    mesh = load_asset(files["glb"])
    assert mesh.n_triangles == 24
    # node a: 4×2×6 box centred at x = 10; node b: 2×2×2 box centred at y = 5 + 1
    np.testing.assert_allclose(mesh.bounds, [[-1, -1, -3], [12, 7, 3]], atol=1e-6)
    far_x = mesh.vertices[:, 0] > 7.5  # node a's vertices
    # glTF stores the base colour factor and vertex colours linearly (OBJ: sRGB, as above)
    blue = [c / 255 for c in BLUE]
    np.testing.assert_allclose(mesh.colours[far_x], np.tile(blue, (far_x.sum(), 1)), atol=2e-3)
    assert np.allclose(mesh.colours[~far_x][:, 0], RED[0] / 255, atol=2e-3)


def test_missing_corrupt_empty_and_unsupported_files_name_the_file(files, tmp_path):
    cases = [
        (tmp_path / "nowhere.glb", "no such file"),
        (files["corrupt"], "cannot read"),
        (files["empty"], "no triangles"),
        (tmp_path / "model.stl", "unsupported format"),
    ]
    (tmp_path / "model.stl").write_text("solid x\nendsolid x\n")
    for path, problem in cases:
        with pytest.raises(AssetError) as err:
            load_asset(path)
        assert path.name in str(err.value) and problem in str(err.value), str(err.value)
    zero = tmp_path / "zero.obj"
    zero.write_bytes(b"")
    with pytest.raises(AssetError, match="zero.obj.*empty"):
        load_asset(zero)


def test_cache_follows_the_file(files, tmp_path):
    path = tmp_path / "box.obj"
    _box((2.0, 2.0, 2.0), RED).export(path)
    first = load_asset(path)
    assert load_asset(path) is first  # cached
    _box((2.0, 2.0, 9.0), RED).export(path)
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # a later mtime, whatever the clock
    second = load_asset(path)
    assert second is not first and second.bounds[1, 1] == pytest.approx(9.0)


def test_placement_runway_frame_heading_and_scale(files):
    rwy = EGHF_05
    at = Asset(str(files["obj"]), (300.0, 40.0, 0.0), "runway", heading_deg=0.0)
    v = asset_vertices_enu(at, rwy)
    centre = rwy.to_enu(np.array(300.0), np.array(40.0))
    np.testing.assert_allclose(v[:, :2].mean(axis=0), centre[:2], atol=1e-6)
    assert v[:, 2].min() == pytest.approx(0.0) and v[:, 2].max() == pytest.approx(16.0)
    # the same place given in ENU, the heading then true: the runway's heading
    enu = Asset(str(files["obj"]), tuple(centre), "enu", heading_deg=rwy.heading_deg)
    np.testing.assert_allclose(asset_vertices_enu(enu, rwy), v, atol=1e-6)
    # the GLB's node a (+X in the model) turns from the runway's right to along it at heading -90
    glb = Asset(str(files["glb"]), (0.0, 0.0, 0.0), "runway", heading_deg=-90.0, scale=2.0)
    g = asset_vertices_enu(glb, rwy)
    far = g[np.argmax(g @ rwy.axis_enu)]
    assert far @ rwy.axis_enu == pytest.approx(24.0)  # x = 12, scaled by 2
    rows = asset_solid_rows(replace(glb, surface_id=SurfaceId.TREE), rwy)
    assert rows.shape == (24 * 3, 10) and set(rows[:, 9]) == {float(SurfaceId.TREE)}
    assert np.all(np.abs(np.linalg.norm(rows[:, 3:6], axis=1) - 1) < 1e-5)
    # outward unit normals: each face's normal points away from the box's centre
    obj = asset_solid_rows(at, rwy).reshape(-1, 3, 10)
    outward = np.einsum("ij,ij->i", obj[:, 0, 3:6], obj[:, :, 0:3].mean(axis=1) - v.mean(axis=0))
    assert np.all(outward > 0)


# rendering ----------------------------------------------------------------------------------

INTR = CameraIntrinsics.from_fov(320, 240, 50.0)
POSE = approach_pose(EGHF_05, 250.0, 4.0, aim_along_m=250.0)


@pytest.fixture(scope="module")
def scene(files) -> tuple[Airport, Asset, Asset]:
    near = Asset(str(files["obj"]), (150.0, -45.0, 0.0), "runway", heading_deg=20.0)
    # a tall, wide blue wall behind the near box: it shows above and beside it, and is hidden by it
    far = Asset(str(files["wall"]), (190.0, -50.0, 0.0), "runway", surface_id=SurfaceId.TREE)
    airport = Airport("EGHF", EGHF_05, seed=2, buildings=False, trees=False, assets=(near, far))
    return airport, near, far


def _bbox(asset: Asset) -> tuple[np.ndarray, np.ndarray]:
    uv, z = project_points(asset_vertices_enu(asset, EGHF_05), POSE, INTR)
    assert np.all(z > 0)
    return uv.min(axis=0), uv.max(axis=0)


def test_asset_pixels_fill_their_projected_box_with_their_id_and_depth(renderer, scene):
    airport, near, far = scene
    frame = renderer.draw(airport, POSE, INTR, Weather(), CameraModel(), ids=True, depth=True)
    lo, hi = _bbox(near)
    assert lo[0] > 5 and hi[0] < INTR.width - 5 and lo[1] > 5 and hi[1] < INTR.height - 5  # fully in view
    vv, uu = np.nonzero(frame.ids == SurfaceId.BUILDING)
    assert len(uu) > 200
    assert uu.min() >= lo[0] - 1 and uu.max() <= hi[0] + 1 and vv.min() >= lo[1] - 1 and vv.max() <= hi[1] + 1
    # the silhouette reaches the projected box's sides (a box seen obliquely fills most of it)
    assert uu.min() <= lo[0] + 1.5 and uu.max() >= hi[0] - 1.5 and vv.min() <= lo[1] + 1.5 and vv.max() >= hi[1] - 1.5
    box = np.zeros_like(frame.ids, bool)
    box[int(np.ceil(lo[1])) : int(hi[1]) + 1, int(np.ceil(lo[0])) : int(hi[0]) + 1] = True
    assert (frame.ids[box] == SurfaceId.BUILDING).mean() > 0.6
    # depth: within the near box's vertex depths
    _, z = project_points(asset_vertices_enu(near, EGHF_05), POSE, INTR)
    d = frame.depth[frame.ids == SurfaceId.BUILDING]
    assert d.min() >= z.min() - 0.5 and d.max() <= z.max() + 0.5
    # colour: the red box is red, the blue slab is blue
    rgb = frame.rgb.astype(int)
    red_px = rgb[frame.ids == SurfaceId.BUILDING]
    blue_px = rgb[frame.ids == SurfaceId.TREE]
    assert len(blue_px) > 200
    assert np.median(red_px[:, 0] - red_px[:, 2]) > 30
    assert np.median(blue_px[:, 2] - blue_px[:, 0]) > 30


def test_near_asset_hides_the_far_one(renderer, scene):
    airport, near, far = scene
    frame = renderer.draw(airport, POSE, INTR, ids=True)
    lo, hi = _bbox(near)
    flo, fhi = _bbox(far)
    # the far wall's projected box spans the near box's and overlaps its upper part (it is tall and wide)...
    assert flo[0] < lo[0] - 5 and fhi[0] > hi[0] + 5 and flo[1] < lo[1] - 5 and fhi[1] > lo[1] + 8
    # ...yet where they overlap only the near asset shows, though it was drawn first
    u, v = round((lo[0] + hi[0]) / 2), round((lo[1] + fhi[1]) / 2)
    window = np.s_[v - 2 : v + 3, u - 2 : u + 3]
    assert np.all(frame.ids[window] == SurfaceId.BUILDING)
    assert np.count_nonzero(frame.ids == SurfaceId.TREE) > 200  # and the far one is drawn around it
    # without the near box those pixels are the far one's
    alone = renderer.draw(replace(airport, assets=(far,)), POSE, INTR, ids=True)
    assert np.all(alone.ids[window] == SurfaceId.TREE)


def test_rendering_with_assets_is_deterministic(renderer, scene, files):
    airport, near, _ = scene
    a = renderer.draw(airport, POSE, INTR, Weather(rain=0.3), CameraModel(noise_sigma=2.0), ids=True, seed=4)
    same = Airport("EGHF", EGHF_05, seed=2, buildings=False, trees=False, assets=airport.assets)  # equal, new object
    b = renderer.draw(same, POSE, INTR, Weather(rain=0.3), CameraModel(noise_sigma=2.0), ids=True, seed=4)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.ids, b.ids)
    bare = renderer.draw(
        replace(airport, assets=()), POSE, INTR, Weather(rain=0.3), CameraModel(noise_sigma=2.0), ids=True, seed=4
    )
    assert not np.any(bare.ids == SurfaceId.BUILDING) and not np.array_equal(bare.rgb, a.rgb)


def test_draw_with_a_missing_asset_names_it(renderer, tmp_path):
    gone = Asset(str(tmp_path / "gone.glb"), (100.0, 0.0, 0.0), "runway")
    with pytest.raises(AssetError, match="gone.glb.*no such file"):
        renderer.draw(Airport("EGHF", EGHF_05, assets=(gone,)), POSE, INTR)


def test_asset_type_checks():
    with pytest.raises(ValueError, match="scale"):
        Asset("x.obj", scale=0.0)
    with pytest.raises(ValueError, match="SKY"):
        Asset("x.obj", surface_id=SurfaceId.SKY)
    with pytest.raises(ValueError, match="colour_rgb"):
        Asset("x.obj", colour_rgb=(1.5, 0.0, 0.0))
    with pytest.raises(ValueError, match="assets"):
        Airport("EGHF", EGHF_05, assets=("x.obj",))


# the scenario's scene block and the bridge ---------------------------------------------------

BASE = {"runway_geometry": {"threshold_lat_deg": 52.0, "threshold_lon_deg": -4.0, "heading_deg": 170.0}}


def _world() -> World:
    return World(
        Runway(
            airport="CUSTOM",
            designator="17",
            opposite_designator="",
            threshold_lat_deg=52.0,
            threshold_lon_deg=-4.0,
            elevation_m=0.0,
            heading_deg=170.0,
            length_m=1500.0,
            width_m=30.0,
            displaced_threshold_m=0.0,
            source="scenario",
        )
    )


def test_scene_block_defaults_and_validation():
    assert parse_scenario(BASE).scene.assets == ()
    sc = parse_scenario(
        {
            **BASE,
            "scene": {"assets": [{"path": "a.glb", "along_m": 300, "cross_m": -60, "heading_deg": 15, "scale": 2}]},
        }
    )
    a = sc.scene.assets[0]
    assert (a.path, a.along_m, a.cross_m, a.heading_deg, a.scale, a.surface) == ("a.glb", 300, -60, 15, 2, "building")
    bad = [
        ({"assets": [{"path": "a.glb", "bogus": 1}]}, "scene.assets.0.bogus", "unknown key"),
        ({"assets": [{"path": "a.glb", "scale": 0}]}, "scene.assets.0.scale", "greater than 0"),
        ({"assets": [{"along_m": 3}]}, "scene.assets.0.path", "required"),
        ({"assets": [{"path": "a.glb", "surface": "sky"}]}, "scene.assets.0.surface", "building"),
        ({"assets": [{"path": "a.glb", "colour_rgb": [2, 0, 0]}]}, "scene.assets.0", "[0, 1]"),
        ({"asset": []}, "scene.asset", "unknown key"),
    ]
    for block, where, what in bad:
        with pytest.raises(InputError) as err:
            parse_scenario({**BASE, "scene": block}, "s.yaml")
        assert err.value.field == where and what in err.value.message, (block, err.value)


def test_bridge_resolves_paths_beside_the_scenario_and_checks_the_files(files, tmp_path):
    sub = tmp_path / "sc"
    sub.mkdir()
    (sub / "models").mkdir()
    (sub / "models" / "box.obj").write_bytes(files["obj"].read_bytes())
    doc = sub / "s.yaml"
    doc.write_text(
        "runway_geometry: {threshold_lat_deg: 52, threshold_lon_deg: -4, heading_deg: 170}\n"
        "scene:\n  assets:\n    - {path: models/box.obj, along_m: 300, cross_m: -60, heading_deg: 15,"
        " surface: tree, colour_rgb: [0.1, 0.2, 0.3]}\n"
    )
    sc = load_scenario(doc)
    airport = bridge.airport_for(_world(), 1, scene=sc.scene, source=doc)
    (a,) = airport.assets
    assert Path(a.path) == (sub / "models" / "box.obj").resolve()
    assert a.frame == "runway" and a.position_m == (300.0, -60.0, 0.0) and a.heading_deg == 15.0
    assert a.surface_id == SurfaceId.TREE and a.colour_rgb == (0.1, 0.2, 0.3)
    assert bridge.airport_for(_world(), 1).assets == ()  # no scene block: none
    missing = parse_scenario({**BASE, "scene": {"assets": [{"path": "models/none.glb"}]}})
    with pytest.raises(InputError) as err:
        bridge.assets_for(missing.scene, doc)
    assert err.value.field == "scene.assets.0.path" and "models/none.glb" in err.value.message
    (sub / "models" / "bad.glb").write_bytes(files["corrupt"].read_bytes())
    corrupt = parse_scenario({**BASE, "scene": {"assets": [{"path": "models/bad.glb"}]}})
    with pytest.raises(InputError) as err:
        bridge.assets_for(corrupt.scene, doc)
    assert err.value.source.endswith("bad.glb") and "cannot read" in err.value.message


def test_shipped_demo_scenario_and_asset(data_dir):
    sc = load_scenario(SCENARIO_DIR / "assets-demo.yaml")
    assets = bridge.assets_for(sc.scene, SCENARIO_DIR / "assets-demo.yaml")
    assert len(assets) == 2 and all(Path(a.path).is_file() for a in assets)
    mesh = load_asset(assets[0].path)
    assert 100 <= mesh.n_triangles <= 1000
    assert mesh.bounds[0, 1] == pytest.approx(0.0) and 20 < mesh.bounds[1, 1] < 40  # stands on the ground, a tower
    assert len(np.unique(mesh.colours.round(3), axis=0)) >= 3  # coloured parts
