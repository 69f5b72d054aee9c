"""The flat layers of a scene (the ground, pavements and runways on z = 0) as the renderer keeps
them on the GPU, what their shaders compile in for a frame, and the unit grid the glare's halo is
drawn on. Split from ``scenes.renderer``."""

from __future__ import annotations

import moderngl
import numpy as np

from scenes import shaders
from scenes.weather import Lighting


def flat_features(lit: Lighting) -> shaders.FlatFeatures:
    """What the ground and pavements must shade under ``lit``: each feature left out adds exactly
    nothing to the frame (its uniform would zero it)."""
    return shaders.FlatFeatures(clouds=lit.clouds is not None and float(lit.clouds.cover) > 0.0,
                                snow=lit.snow_cover >= 0.001, wet=lit.wetness > 0.0)


def unit_grid(nx: int, ny: int) -> np.ndarray:
    """Triangles (two per cell) of an ``nx`` x ``ny`` grid over [0, 1]^2, as (N, 2) float32."""
    u, v = np.meshgrid(np.linspace(0.0, 1.0, nx + 1), np.linspace(0.0, 1.0, ny + 1))
    corner = np.stack([u, v], axis=-1)
    a, b, c, d = corner[:-1, :-1], corner[:-1, 1:], corner[1:, 1:], corner[1:, :-1]
    return np.stack([a, b, c, a, c, d], axis=2).reshape(-1, 2).astype("f4")


_FLAT_ATTRIBUTES = (("in_xy", 2), ("in_local", 2), ("in_albedo", 3), ("in_id", 1))


class FlatLayer:
    """Flat quads' vertices (on z = 0; xy, runway-frame local, albedo, surface id) and a vertex
    array per program that draws them (the variants of ``shaders.flat_fragment_shader``, the
    depth-only and occluder passes): the same vertices, so the same rasterisation and depth in
    every pass. Several quads are one draw, in their painter's order."""

    def __init__(self, ctx: moderngl.Context, quads: list[tuple[np.ndarray, np.ndarray]],
                 albedo: tuple[float, float, float] | list = (0.0, 0.0, 0.0), surface_id: int | list = 0) -> None:
        n = len(quads)
        albedos = np.broadcast_to(np.asarray(albedo, np.float64).reshape(-1, 3), (n, 3))
        ids = np.broadcast_to(np.asarray(surface_id, np.float64).reshape(-1), (n,))
        rows = [np.column_stack([xy, local, np.tile(a, (4, 1)), np.full(4, i)])
                for (xy, local), a, i in zip(quads, albedos, ids, strict=True)]
        self.ctx = ctx
        self.vbo = ctx.buffer(np.concatenate(rows).astype("f4").tobytes())
        self.ibo = ctx.buffer((np.array([0, 1, 2, 0, 2, 3]) + 4 * np.arange(n)[:, None]).astype("i4").tobytes())
        self._vaos: dict[int, moderngl.VertexArray] = {}

    def vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        v = self._vaos.get(prog.glo)
        if v is None:
            fmt, names = [], []
            for name, k in _FLAT_ATTRIBUTES:  # attributes the program does not read are skipped
                if name in prog:
                    fmt.append(f"{k}f")
                    names.append(name)
                else:
                    fmt.append(f"{4 * k}x")
            v = self.ctx.vertex_array(prog, [(self.vbo, " ".join(fmt), *names)], self.ibo)
            self._vaos[prog.glo] = v
        return v

    def render(self, prog: moderngl.Program) -> None:
        self.vao(prog).render()

    def release(self) -> None:
        for v in self._vaos.values():
            v.release()
        self.vbo.release()
        self.ibo.release()
