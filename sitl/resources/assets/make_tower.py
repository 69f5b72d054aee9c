"""Writes control_tower.obj (+ .mtl): a small airfield control tower, a few hundred triangles.

Run from anywhere: ``python scenes/assets/make_tower.py``. The model is +Y up (the OBJ/glTF
convention ``scenes.assets`` takes by default), metres, its base centred on the origin; the cab's
glazing faces every way, the stair block is on the model's +X side.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def _part(mesh: trimesh.Trimesh, rgb: tuple[int, int, int], y0: float, x: float = 0.0, z: float = 0.0):
    """``mesh`` (z-up from trimesh.creation) turned +Y up, its base at height y0, coloured."""
    mesh = mesh.copy()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z-up -> y-up
    lo = mesh.bounds[0]
    mesh.apply_translation([x, y0 - lo[1], z])
    mesh.visual.face_colors = [*rgb, 255]
    return mesh


def build() -> trimesh.Trimesh:
    concrete, white, glass, roof, red = (178, 176, 170), (225, 225, 220), (40, 70, 95), (70, 70, 75), (200, 40, 30)
    parts = [
        _part(trimesh.creation.box((14.0, 10.0, 4.0)), concrete, 0.0),  # base building
        _part(trimesh.creation.cylinder(radius=2.6, height=18.0, sections=16), white, 4.0),  # shaft
        _part(trimesh.creation.box((2.4, 2.4, 18.0)), concrete, 4.0, x=3.2),  # stair block
        _part(trimesh.creation.cylinder(radius=4.2, height=0.8, sections=16), concrete, 22.0),  # cab floor
        _part(trimesh.creation.cylinder(radius=4.0, height=3.2, sections=12), glass, 22.8),  # glazed cab
        _part(trimesh.creation.cylinder(radius=4.6, height=0.6, sections=16), roof, 26.0),  # roof slab
        _part(trimesh.creation.cylinder(radius=0.15, height=3.0, sections=8), red, 26.6),  # mast
    ]
    return trimesh.util.concatenate(parts)


def main() -> None:
    mesh = build()
    path = HERE / "control_tower.obj"
    mesh.export(path, include_normals=False)
    print(f"{path}: {len(mesh.faces)} triangles, bounds {mesh.bounds.round(2).tolist()}")


if __name__ == "__main__":
    main()
