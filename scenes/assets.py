"""Optional 3-D assets (OBJ, glTF/GLB) placed in the airport, loaded with trimesh.

An ``Asset`` names a mesh file and where it stands: a position in the airport's ENU frame or in
the landing runway's frame (along, right), a heading, a uniform scale and the surface id its
pixels get in ``Frame.ids``. The renderer draws assets with the same flat, lit and fogged
shading as the procedural buildings, so they take part in depth and ids like any other solid.

Model axes. glTF is +Y up by specification, and OBJ files exported by the usual tools are too, so
``up_axis="y"`` is the default: model (x, y, z) → local (x, -z, y), i.e. the model's +X points
east and its -Z (glTF's "back") north before the heading turns it. ``up_axis="z"`` takes the model
as already z-up (x east, y north). The model's origin is put at ``position_m``; a model whose base
is at y = 0 (z = 0) therefore stands on the ground.

Colour. Vertex colours, else the base colour texture sampled at the vertices, else the material's
base colour (glTF ``baseColorFactor``, OBJ ``Kd``), else a neutral grey, per vertex, as linear
albedo. Colour spaces follow the formats: in glTF vertex colours and factors are linear and
textures sRGB (the glTF specification); in OBJ, which says nothing, everything is taken as sRGB
display values, as MeshLab and trimesh write them. Faces are shaded flat, with the mean albedo
of their three corners. ``Asset.colour_rgb`` (linear albedo) overrides the file's colours.

Loaded meshes are cached by (path, mtime, size): editing the file between frames reloads it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

from scenes.types import RunwayGeometry, SurfaceId, _check

ASSET_SUFFIXES = (".obj", ".gltf", ".glb")
DEFAULT_ALBEDO = (0.45, 0.45, 0.45)  # linear, for meshes with no colour at all
MAX_TRIANGLES = 2_000_000
AssetFrame = Literal["enu", "runway"]
UpAxis = Literal["y", "z"]


class AssetError(ValueError):
    """An asset file that cannot be used; the message names the file."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"scenes: asset '{self.path}': {problem}")


@dataclass(frozen=True)
class Asset:
    """One mesh file placed in the airport.

    ``frame="enu"``: ``position_m`` is (east, north, up) in the airport's ENU frame and
    ``heading_deg`` a true heading (clockwise from north) of the model's local north.
    ``frame="runway"``: ``position_m`` is (along, right, up) in the landing runway's frame and
    ``heading_deg`` is relative to the landing direction (clockwise; 0: local north along the
    runway). ``colour_rgb`` is a linear albedo overriding the file's colours.
    """

    path: str
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: AssetFrame = "enu"
    heading_deg: float = 0.0
    scale: float = 1.0
    surface_id: SurfaceId = SurfaceId.BUILDING
    colour_rgb: tuple[float, float, float] | None = None
    up_axis: UpAxis = "y"

    def __post_init__(self) -> None:
        _check(bool(str(self.path)), "asset path must not be empty")
        p = np.asarray(self.position_m, dtype=np.float64)
        _check(
            p.shape == (3,) and bool(np.all(np.isfinite(p))),
            f"asset position_m must be 3 finite values, got {self.position_m}",
        )
        _check(self.frame in ("enu", "runway"), f"asset frame must be 'enu' or 'runway', got {self.frame!r}")
        _check(math.isfinite(self.heading_deg), f"asset heading_deg must be finite, got {self.heading_deg}")
        _check(
            self.scale > 0 and math.isfinite(self.scale), f"asset scale must be a finite value > 0, got {self.scale}"
        )
        _check(
            isinstance(self.surface_id, SurfaceId) and self.surface_id != SurfaceId.SKY,
            f"asset surface_id must be a SurfaceId other than SKY, got {self.surface_id!r}",
        )
        if self.colour_rgb is not None:
            c = np.asarray(self.colour_rgb, dtype=np.float64)
            _check(
                c.shape == (3,) and bool(np.all((c >= 0) & (c <= 1))),
                f"asset colour_rgb must be 3 values in [0, 1], got {self.colour_rgb}",
            )
        _check(self.up_axis in ("y", "z"), f"asset up_axis must be 'y' or 'z', got {self.up_axis!r}")


@dataclass(frozen=True)
class AssetMesh:
    """A loaded mesh in model coordinates (the file's own axes and units).

    vertices: (V, 3) float64; faces: (F, 3) int64 indices; colours: (V, 3) float32 linear albedo.
    The arrays are shared by the cache and read-only.
    """

    path: str
    vertices: np.ndarray
    faces: np.ndarray
    colours: np.ndarray

    @property
    def n_triangles(self) -> int:
        return len(self.faces)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of the model-space bounding box."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _vertex_colours(mesh, linear_file: bool) -> np.ndarray:
    """(V, 3) linear albedo of one trimesh.Trimesh, from its visual. ``linear_file``: the format
    stores vertex colours and material factors linearly (glTF)."""
    n = len(mesh.vertices)
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    rgba, srgb = None, not linear_file
    if kind == "texture":
        material = getattr(visual, "material", None)
        image = getattr(material, "image", None) or getattr(material, "baseColorTexture", None)
        uv = getattr(visual, "uv", None)
        if image is not None and uv is not None and len(uv) == n:
            try:
                rgba, srgb = np.asarray(visual.to_color().vertex_colors), True  # textures are sRGB
            except Exception:  # noqa: BLE001 - a broken texture falls back to the base colour
                rgba = None
        if rgba is None and material is not None:
            main = getattr(material, "main_color", None)
            if main is not None:
                rgba, srgb = np.tile(np.asarray(main)[:4], (n, 1)), not linear_file
    elif kind in ("vertex", "face"):
        rgba = np.asarray(visual.vertex_colors)
    if rgba is None or rgba.shape[0] != n:
        return np.tile(np.asarray(DEFAULT_ALBEDO, np.float32), (n, 1))
    c = rgba[:, :3] / 255.0
    return (_srgb_to_linear(c) if srgb else c).astype(np.float32)


@lru_cache(maxsize=64)
def _load_cached(path: str, mtime_ns: int, size: int) -> AssetMesh:
    del mtime_ns, size  # part of the cache key only
    try:
        import trimesh
    except ImportError as exc:  # a declared dependency; say so plainly if it is missing
        raise AssetError(path, "trimesh is not installed (pip install trimesh)") from exc
    try:
        scene = trimesh.load_scene(path)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds on bad files
        raise AssetError(path, f"cannot read the file ({type(exc).__name__}: {exc})") from None
    verts, faces, cols = [], [], []
    base = 0
    for node in sorted(scene.graph.nodes_geometry):
        transform, name = scene.graph[node]
        mesh = scene.geometry.get(name)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue  # paths, point clouds and empty meshes draw nothing
        v = np.asarray(mesh.vertices, dtype=np.float64)
        v = v @ np.asarray(transform)[:3, :3].T + np.asarray(transform)[:3, 3]
        verts.append(v)
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + base)
        cols.append(_vertex_colours(mesh, linear_file=Path(path).suffix.lower() in (".gltf", ".glb")))
        base += len(v)
    if not faces:
        raise AssetError(path, "the file holds no triangles")
    vertices, tris = np.concatenate(verts), np.concatenate(faces)
    if len(tris) > MAX_TRIANGLES:
        raise AssetError(path, f"{len(tris)} triangles, more than the {MAX_TRIANGLES} the renderer takes")
    if not np.all(np.isfinite(vertices)):
        raise AssetError(path, "the mesh has non-finite vertex coordinates")
    out = AssetMesh(path, vertices, tris, np.concatenate(cols))
    for a in (out.vertices, out.faces, out.colours):
        a.setflags(write=False)
    return out


def load_asset(path: str | os.PathLike) -> AssetMesh:
    """Load an OBJ, glTF or GLB file as one triangle mesh (every node of a scene, with its
    transform). Raises ``AssetError`` naming the file if it is missing, unreadable or empty."""
    p = Path(path)
    if p.suffix.lower() not in ASSET_SUFFIXES:
        raise AssetError(p, f"unsupported format '{p.suffix}'; use one of {', '.join(ASSET_SUFFIXES)}")
    try:
        st = p.stat()
    except OSError:
        raise AssetError(p, "no such file") from None
    if not p.is_file():
        raise AssetError(p, "not a file")
    if st.st_size == 0:
        raise AssetError(p, "the file is empty")
    return _load_cached(str(p.resolve()), st.st_mtime_ns, st.st_size)


def asset_stamp(asset: Asset) -> tuple[str, int, int]:
    """What identifies the loaded content of ``asset``'s file (for caches of derived data)."""
    p = Path(asset.path)
    try:
        st = p.stat()
    except OSError:
        return (str(p), -1, -1)
    return (str(p.resolve()), st.st_mtime_ns, st.st_size)


def _model_to_local(up_axis: UpAxis) -> np.ndarray:
    if up_axis == "y":
        return np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # (x, y, z) -> (x, -z, y)
    return np.eye(3)


def asset_transform(asset: Asset, runway: RunwayGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) rotation·scale and (3,) translation taking model coordinates to ENU."""
    pos = np.asarray(asset.position_m, dtype=np.float64)
    heading = asset.heading_deg
    if asset.frame == "runway":
        origin = runway.to_enu(np.array(pos[0]), np.array(pos[1])) + np.array([0.0, 0.0, pos[2]])
        heading += runway.heading_deg
    else:
        origin = pos
    h = math.radians(heading)
    # local north turned to the heading: clockwise seen from above, i.e. -heading about +z
    c, s = math.cos(h), math.sin(h)
    yaw = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return asset.scale * yaw @ _model_to_local(asset.up_axis), origin


def asset_vertices_enu(asset: Asset, runway: RunwayGeometry) -> np.ndarray:
    """(V, 3) vertices of ``asset`` in the airport's ENU frame."""
    m, t = asset_transform(asset, runway)
    return load_asset(asset.path).vertices @ m.T + t


def asset_solid_rows(asset: Asset, runway: RunwayGeometry) -> np.ndarray:
    """(3F, 10) float32 rows of flat-shaded triangles, as the renderer's solids take them:
    pos3, normal3, albedo3, id."""
    mesh = load_asset(asset.path)
    m, t = asset_transform(asset, runway)
    v = mesh.vertices @ m.T + t
    tri = v[mesh.faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    keep = length[:, 0] > 1e-12  # degenerate faces cover no pixels and have no normal
    tri, n = tri[keep], n[keep] / length[keep]
    if asset.colour_rgb is not None:
        albedo = np.tile(np.asarray(asset.colour_rgb, np.float64), (len(tri), 1))
    else:
        albedo = mesh.colours[mesh.faces[keep]].mean(axis=1)
    f = len(tri)
    rows = np.empty((f, 3, 10), np.float32)
    rows[:, :, 0:3] = tri
    rows[:, :, 3:6] = n[:, None, :]
    rows[:, :, 6:9] = albedo[:, None, :]
    rows[:, :, 9] = float(int(asset.surface_id))
    return rows.reshape(-1, 10)
