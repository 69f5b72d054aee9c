"""The ground under the approach: a terrain mesh from ``TerrainGrid``, water, and the orthophoto.

Drawn instead of the flat ground quad when an airport carries ``terrain`` or ``imagery`` (without
either the renderer draws exactly what it drew before). The pieces:

- **Mesh** (``terrain_mesh``): a structured grid in the landing runway's frame. Lines are the
  grid's spacing apart (30..250 m) over the airfield; beyond it each step grows by a fixed ratio
  (slower along the approach, faster beyond the grid where the ground is the grid's edge value),
  out to the ground's half extent, and the across lines fan out with the along step so that far
  cells stay about square. It is drawn in blocks culled against the view, back faces culled,
  each block at the level of detail the view needs (``scenes.terrain_lod``: every n-th line along
  and across, chosen per frame by the height error on the screen, the shading and the haze;
  skirts close the seams between blocks drawn apart).
- **Flat layers on top**: the terrain is drawn first as a depth-tested solid; the flat layers
  (taxiways, apron, runways, all at z = 0) follow in painter's order with depth test '<=' and a
  polygon offset towards the camera, without depth writes. Where the terrain is flat at z = 0 they
  win by the offset; where a hill or ridge stands in front of them the terrain's depth hides them.
- **Shadows** (``scenes.terrain_shadow``): the share of the sun each vertex sees over the ridges
  towards it, per vertex, once per sun direction.
- **Water** from ``TerrainGrid.water``: the mask, smoothed by a Gaussian of ``WATER_BLUR_CELLS``,
  is a linearly filtered texture thresholded at 0.5 per pixel, so the coastline follows the line
  the grid's staircase approximates (smooth at any range), anti-aliased over one pixel's footprint.
  The blocks that hold water are drawn by the land's program with the water compiled in (no
  second pass over them); the water mirrors the sky from ``sky_gl.SkyMap``.
- **Orthophoto**: a mipmapped texture sampled by ENU position, blended into the procedural ground
  over a soft border inside its extent.

Ids: ``WATER`` where the mask says water; ``GRASS`` where the ground is at the runway's level
(``|z| < FLAT_TOLERANCE_M``, the flattened airfield and any plain at that height); ``TERRAIN``
elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import moderngl
import numpy as np

from scenes.shaders import SCENE_OUTPUTS
from scenes.sky_gl import SKY_MAP_GLSL
from scenes.terrain_lod import (
    BLOCK_QUADS,
    TerrainMesh,
    block_distance,
    build_mesh,
    choose_levels,
    plan_draws,
    shading_error,
    vertex_fog_ok,
)
from scenes.terrain_shadow import sun_visibility
from scenes.types import Airport, Orthophoto, RunwayGeometry, TerrainGrid

NEAR_DETAIL_M = 900.0  # grass detail (value noise) fades out by this range, as on the flat ground
FLAT_TOLERANCE_M = 0.5  # ground within this of the runway's level is the flat airfield (GRASS id)
CORE_MARGIN_M = 1500.0  # the core's reach beyond the runway's ends and sides
MIN_CORE_STEP_M = 30.0
MAX_CORE_STEP_M = 250.0
GROWTH_APPROACH = 1.045  # step ratio along the approach (before the landing threshold)
GROWTH_ACROSS = 1.07  # across the runway axis and beyond the far end
GROWTH_BEYOND_GRID = 1.4  # outside the grid the ground is the edge value: few lines suffice
WATER_BLUR_CELLS = 1.2  # Gaussian sigma of the water mask's smoothing, cells (water narrower than ~2 cells fades)
PHOTO_ANISOTROPY = 8.0  # the photo seen at a grazing angle stays sharp along the view (trilinear blurs it)
MAX_TEXTURE = 8192  # larger masks and photos are decimated to this (llvmpipe allows 16384)
# Flat layers over the terrain: (factor, units) of glPolygonOffset, towards the camera. Units of
# the 24-bit depth buffer; a few units are metres at 10 km, far less than any hill in front.
FLAT_OFFSET = (-1.0, -4.0)
# The winding of the mesh's upward faces in the window: the runway frame (along, right, up) is
# left-handed and the projection flips rows (GL row 0 is the image's top row).
FRONT_FACE = "ccw"


def needs_terrain(airport: Airport) -> bool:
    """Whether the airport's ground is drawn by this module rather than as the flat quad."""
    return airport.terrain is not None or airport.imagery is not None


def graded_axis(core_lo: float, core_hi: float, step: float, grow_lo: float, grow_hi: float,
                grid_lo: float, grid_hi: float, half_extent: float) -> np.ndarray:
    """Sorted 1-D line positions: ``step`` apart over [core_lo, core_hi], then steps growing by
    ``grow_lo`` / ``grow_hi`` outwards (by ``GROWTH_BEYOND_GRID`` past ``grid_lo`` / ``grid_hi``),
    ending exactly at ±``half_extent``."""
    n = max(1, math.ceil((core_hi - core_lo) / step))
    core = np.linspace(core_lo, core_hi, n + 1)

    def outwards(start: float, sign: float, grow: float, grid_edge: float) -> list[float]:
        out, x, s = [], start, step
        while True:
            s *= GROWTH_BEYOND_GRID if sign * x > sign * grid_edge else grow
            x += sign * s
            if sign * x >= half_extent - 0.25 * s:
                out.append(sign * half_extent)
                return out
            out.append(x)

    lo = outwards(core_lo, -1.0, grow_lo, grid_lo)[::-1]
    hi = outwards(core_hi, 1.0, grow_hi, grid_hi)
    return np.concatenate([lo, core, hi])


def terrain_mesh(grid: TerrainGrid, runway: RunwayGeometry, half_extent_m: float) -> TerrainMesh:
    """The level-of-detail mesh of ``grid`` around ``runway`` out to ``half_extent_m`` (see the
    module docstring); heights by ``grid.height_at`` (bilinear, the edge value beyond the grid)."""
    h = np.asarray(grid.heights_m)
    if float(h.max()) == float(h.min()):  # flat: two triangles, as the flat ground quad
        along = across = np.array([-half_extent_m, half_extent_m])
        aa, rr = np.meshgrid(along, across, indexing="ij")
    else:
        rows, cols = h.shape
        ex = grid.east_min_m + np.array([0.0, cols - 1, 0.0, cols - 1]) * grid.spacing_m
        ny = grid.north_min_m + np.array([0.0, 0.0, rows - 1, rows - 1]) * grid.spacing_m
        rel = np.column_stack([ex, ny])
        a_grid, r_grid = rel @ runway.axis_enu[:2], rel @ runway.right_enu[:2]
        step = float(np.clip(grid.spacing_m, MIN_CORE_STEP_M, MAX_CORE_STEP_M))
        s0 = -runway.displaced_threshold_m - CORE_MARGIN_M
        s1 = runway.length_m - runway.displaced_threshold_m + CORE_MARGIN_M
        w = runway.width_m / 2 + CORE_MARGIN_M
        along = graded_axis(s0, s1, step, GROWTH_APPROACH, GROWTH_ACROSS, a_grid.min(), a_grid.max(), half_extent_m)
        across = graded_axis(-w, w, step, GROWTH_ACROSS, GROWTH_ACROSS, r_grid.min(), r_grid.max(), half_extent_m)
        # Fan out beyond the core: on a row whose along step is k times the core step, the across
        # lines spread k times wider, so far cells stay about square (the tensor grid's long thin
        # slivers near the horizon would each cost llvmpipe a whole shaded pixel block).
        # The spread is linear in the along position within each block of BLOCK_QUADS rows (its
        # knots on the blocks' first rows), so an across line is straight within a block: a level
        # of detail that skips rows (scenes.terrain_lod) keeps the block's edges where its
        # neighbours have them, instead of cutting the corners of a bent line (tens of metres where
        # the approach's rows fan out of the core).
        spread = np.maximum(1.0, np.gradient(along) / step)
        knots = np.unique(np.append(np.arange(0, len(along), BLOCK_QUADS), len(along) - 1))
        spread = np.interp(along, along[knots], spread[knots])
        aa, rr = np.meshgrid(along, across, indexing="ij")
        rr = np.clip(rr * spread[:, None], -half_extent_m, half_extent_m)
    enu = runway.to_enu(aa, rr)
    z = grid.height_at(enu[..., 0], enu[..., 1])
    # normals by central differences over about a cell of the grid (or of the mesh, if coarser)
    eps = np.maximum(grid.spacing_m, 0.5 * np.gradient(aa, axis=0)) if aa.shape[0] > 2 else np.full(aa.shape, 1.0)
    gx = (grid.height_at(enu[..., 0] + eps, enu[..., 1]) - grid.height_at(enu[..., 0] - eps, enu[..., 1])) / (2 * eps)
    gy = (grid.height_at(enu[..., 0], enu[..., 1] + eps) - grid.height_at(enu[..., 0], enu[..., 1] - eps)) / (2 * eps)
    normal = np.stack([-gx, -gy, np.ones_like(z)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    verts = np.concatenate([enu[..., :2], z[..., None], normal], axis=-1).reshape(-1, 6).astype("f4")
    na = z.shape[0]
    # the across lines' positions on a row that is not fanned out (the core's finest step): the
    # levels' interpolation is taken over (along, across) as the grid was laid out
    across_row = rr[int(np.argmin(np.gradient(aa[:, 0])))] if na > 2 else rr[0]
    return build_mesh(verts, z.shape, aa[:, 0], across_row, FLAT_TOLERANCE_M)


def box_corners(blocks: np.ndarray) -> np.ndarray:
    """(K, 8, 4) homogeneous ENU corners of the blocks' boxes."""
    lo, hi = blocks[:, 2:5], blocks[:, 5:8]
    pick = np.array([[(k >> b) & 1 for b in range(3)] for k in range(8)], bool)  # (8, 3)
    c = np.where(pick[None], hi[:, None], lo[:, None])
    return np.concatenate([c, np.ones(c.shape[:2] + (1,))], axis=-1)


def in_view(corners: np.ndarray, mvp: np.ndarray) -> np.ndarray:
    """(K,) bool: the view frustum of ``mvp`` (clip from ENU) may see the block with these
    ``box_corners``. Conservative: a block is out only when all eight corners of its box are
    outside one of the six clip planes."""
    clip = corners @ mvp.T  # (K, 8, 4)
    w = clip[..., 3]
    out = np.zeros(len(corners), bool)
    for axis in range(3):
        out |= np.all(clip[..., axis] > w, axis=1) | np.all(clip[..., axis] < -w, axis=1)
    return ~out


def _decimated(a: np.ndarray) -> np.ndarray:
    """Every k-th row and column so that neither side exceeds ``MAX_TEXTURE``."""
    k = max(1, math.ceil(max(a.shape[:2]) / MAX_TEXTURE))
    return np.ascontiguousarray(a[::k, ::k])


# -- GPU side ------------------------------------------------------------------------------------
@dataclass
class TerrainGPU:
    """The mesh, water mask and photo on the GPU. Vertex arrays are made per program that draws
    the mesh (the variants of ``fragment_shader``), when first asked for."""

    ctx: moderngl.Context
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    blocks: np.ndarray  # TerrainMesh.blocks
    corners: np.ndarray  # box_corners(blocks)
    mesh: TerrainMesh  # its levels of detail (ranges, errors, interpolation)
    water: moderngl.Texture | None
    water_map: tuple[float, float, float, float]  # texture origin (e, n) and 1/size (e, n), metres
    photo: moderngl.Texture | None
    photo_map: tuple[float, float, float, float]  # east_min, north_min, east_max, north_max
    photo_border_m: float
    imagery_runways: bool  # the photo shows the runways: their colour is not drawn over it
    water_blocks: np.ndarray | None  # (K,) bool: blocks that may hold water (None: no water)
    grid: TerrainGrid  # the heights the mesh was made from (the shadows march over them)
    positions: np.ndarray  # (N, 3) float32: the mesh's vertices, ENU
    sun_vbo: moderngl.Buffer  # (N,) float32: the share of the sun's disc each vertex sees
    flat_point: np.ndarray  # (3,) ENU: where the flat layers' share of the sun is taken (mid-runway)
    sun_for: tuple | None = None  # the sun direction sun_vbo and flat_sun hold
    flat_sun: float = 1.0  # the share of the sun the airfield's flat layers see
    shade_error: np.ndarray | None = None  # (L, K): the levels' shading error for sun_for (light_for)
    sea_blocks: np.ndarray | None = None  # (K,) bool: blocks that are water all over (None: no water)
    _vaos: dict[int, moderngl.VertexArray] = field(default_factory=dict)

    def vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        v = self._vaos.get(prog.glo)
        if v is None:
            layout = "3f 3f" if "in_normal" in prog else "3f 12x"
            names = ("in_pos", "in_normal") if "in_normal" in prog else ("in_pos",)
            content = [(self.vbo, layout, *names)]
            if "in_sun" in prog:
                content.append((self.sun_vbo, "1f", "in_sun"))
            v = self.ctx.vertex_array(prog, content, self.ibo)
            self._vaos[prog.glo] = v
        return v

    def light_for(self, sun_dir: np.ndarray) -> None:
        """The terrain's shadows for ``sun_dir`` (``scenes.terrain_shadow``), and the share of the
        sun seen at ``flat_point``, which the flat layers (runways, taxiways) take as theirs:
        computed when the sun differs from the last frame's (a run's sun stays put: once per run)."""
        key = tuple(round(float(v), 6) for v in sun_dir)
        if key != self.sun_for:
            sun = np.asarray(sun_dir, np.float64)
            m = self.mesh
            seen = sun_visibility(self.grid, self.positions[:m.grid_vertices], sun)
            self.sun_vbo.write(np.concatenate([seen, seen[m.skirt_parent]]).astype(np.float32).tobytes())
            self.flat_sun = float(sun_visibility(self.grid, self.flat_point[None], sun)[0])
            self.shade_error = shading_error(m, seen, sun)
            self.sun_for = key

    def release(self) -> None:
        for o in (*self._vaos.values(), self.vbo, self.ibo, self.sun_vbo, self.water, self.photo):
            if o is not None:
                o.release()


def photo_border_m(photo: Orthophoto) -> float:
    """Width of the soft border inside the photo's extent over which it fades into the
    procedural ground: 5 % of its shorter side, at most 150 m."""
    return min(150.0, 0.05 * min(photo.east_max_m - photo.east_min_m, photo.north_max_m - photo.north_min_m))


def has_water(airport: Airport) -> bool:
    grid = airport.terrain
    return grid is not None and grid.water is not None and bool(np.any(grid.water))


def build_terrain_gpu(ctx: moderngl.Context, airport: Airport, half_extent_m: float) -> TerrainGPU:
    """The mesh, water mask and photo of ``airport`` on the GPU."""
    grid = airport.terrain
    if grid is None:  # imagery only: flat ground at the runway's level
        grid = TerrainGrid(np.zeros((2, 2), np.float32), -half_extent_m, -half_extent_m, half_extent_m)
    mesh = terrain_mesh(grid, airport.runway, half_extent_m)
    vbo = ctx.buffer(mesh.vertices.tobytes())
    ibo = ctx.buffer(mesh.indices.tobytes())
    water, water_map, water_blocks, sea_blocks = None, (0.0, 0.0, 1.0, 1.0), None, None
    if has_water(airport):
        k = max(1, math.ceil(max(grid.water.shape) / MAX_TEXTURE))
        # Smoothed before the bilinear lookup: the 0.5 contour of a bilinearly interpolated binary
        # mask is still its staircase with rounded corners (up to half a cell off a straight coast);
        # after a blur of about a cell it follows the coast the staircase approximates.
        mask = cv2.GaussianBlur(_decimated(np.asarray(grid.water).astype(np.float32)), (0, 0), WATER_BLUR_CELLS,
                                borderType=cv2.BORDER_REPLICATE)
        mask = np.round(mask * 255).astype(np.uint8)
        water = ctx.texture(mask.shape[::-1], 1, mask.tobytes(), dtype="f1", alignment=1)
        water.filter = (moderngl.LINEAR, moderngl.LINEAR)
        water.repeat_x = water.repeat_y = False  # the edge value beyond the grid
        s = grid.spacing_m * k
        # texel (j, i) centre at the grid node east_min + j s, north_min + i s
        water_map = (grid.east_min_m - s / 2, grid.north_min_m - s / 2, 1.0 / (mask.shape[1] * s),
                     1.0 / (mask.shape[0] * s))
        water_blocks, sea_blocks = _block_water(mesh.blocks, mask, water_map)
    photo, photo_map, border = None, (0.0, 0.0, 1.0, 1.0), 1.0
    img = airport.imagery
    if img is not None:
        rgb = _decimated(np.asarray(img.rgb)[::-1])  # texture row 0 is the south edge
        photo = ctx.texture((rgb.shape[1], rgb.shape[0]), 3, rgb.tobytes(), alignment=1)
        photo.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        photo.repeat_x = photo.repeat_y = False
        photo.build_mipmaps()
        photo.anisotropy = PHOTO_ANISOTROPY
        photo_map = (img.east_min_m, img.north_min_m, img.east_max_m, img.north_max_m)
        border = photo_border_m(img)
    positions = np.ascontiguousarray(mesh.vertices[:, :3])
    sun_vbo = ctx.buffer(np.ones(len(positions), np.float32).tobytes())
    mid = airport.runway.to_enu(airport.runway.length_m / 2, 0.0)
    flat_point = np.array([mid[0], mid[1], float(grid.height_at(mid[0], mid[1])) + 1.0])
    return TerrainGPU(ctx, vbo, ibo, mesh.blocks, box_corners(mesh.blocks), mesh, water, water_map, photo,
                      photo_map, border, airport.imagery_runways, water_blocks, grid, positions, sun_vbo,
                      flat_point, sea_blocks=sea_blocks)


def _block_water(blocks: np.ndarray, mask: np.ndarray, water_map: tuple[float, float, float, float]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(K,) bool twice: some of the block's ENU box may be water, all of it is (the smoothed
    ``mask``, rows south to north, 0..255, thresholded at half by the shader after its bilinear
    lookup: a pixel can be water only next to a texel of 128 or more, and is surely water where
    all four are). Beyond the mask the lookup clamps to its edge, so a box there reads the edge's
    texels."""
    rows, cols = mask.shape
    wet, sea = np.zeros(len(blocks), bool), np.zeros(len(blocks), bool)
    for k, b in enumerate(blocks):
        j0, j1 = np.floor((b[[2, 5]] - water_map[0]) * water_map[2] * cols).astype(np.int64)
        i0, i1 = np.floor((b[[3, 6]] - water_map[1]) * water_map[3] * rows).astype(np.int64)
        j0, j1 = np.clip(j0 - 1, 0, cols - 1), np.clip(j1 + 2, 1, cols)
        i0, i1 = np.clip(i0 - 1, 0, rows - 1), np.clip(i1 + 2, 1, rows)
        j1, i1 = max(j1, j0 + 1), max(i1, i0 + 1)
        m = mask[i0:i1, j0:j1]
        wet[k], sea[k] = bool((m >= 127).any()), bool((m >= 128).all())
    return wet, sea


def draw_terrain(ctx: moderngl.Context, t: TerrainGPU, mvp: np.ndarray, eye: np.ndarray,
                 program: Callable[[bool, int, bool], moderngl.Program], focal_px: float,
                 beta_per_m: float) -> np.ndarray:
    """The blocks of the mesh the view may see, each at its level of detail (``choose_levels``),
    each by the land's program it needs: ``program(near, water, pixel_fog)`` gives the
    ``fragment_shader`` variant with close-range detail (blocks within ``NEAR_DETAIL_M`` of
    ``eye``), with the water (1: blocks that may hold water; 2: blocks that are water all over,
    which skip the land's code), with the haze per pixel (where the vertices' would err,
    ``vertex_fog_ok``). Back faces culled (a height field seen from above
    shows only its front faces, and llvmpipe skips culled triangles before setting them up).
    Returns the blocks' levels."""
    ctx.enable(moderngl.CULL_FACE)
    ctx.front_face, ctx.cull_face = FRONT_FACE, "back"
    mesh = t.mesh
    dist = block_distance(mesh.blocks, eye)
    level = choose_levels(mesh, eye, focal_px, beta_per_m, t.shade_error, dist)
    seen = in_view(t.corners, mvp)
    near = dist < NEAR_DETAIL_M  # some of the block is within the close-range detail's reach
    wet = t.water_blocks if t.water_blocks is not None else np.zeros_like(seen)
    sea = t.sea_blocks if t.sea_blocks is not None else np.zeros_like(seen)
    k = np.arange(len(level))
    pixel_fog = ~vertex_fog_ok(mesh, np.maximum(dist, 1.0), beta_per_m)[level, k]
    # the program each block is drawn with: (sea, near, wet, pixel_fog) as bits; -1 out of view
    group = np.where(seen, sea * 8 + near * 4 + wet * 2 + pixel_fog, -1)
    for g, (surfaces, skirts) in plan_draws(mesh, level, group).items():
        vao = t.vao(program(bool(g & 4), 2 if g & 8 else int(bool(g & 2)), bool(g & 1)))
        for first, count in surfaces:
            vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        if skirts:  # one-sided strips, seen from either side
            ctx.disable(moderngl.CULL_FACE)
            for first, count in skirts:
                vao.render(moderngl.TRIANGLES, vertices=count, first=first)
            ctx.enable(moderngl.CULL_FACE)
    ctx.disable(moderngl.CULL_FACE)
    ctx.front_face = "ccw"
    return level


def set_terrain_uniforms(prog: moderngl.Program, t: TerrainGPU, setter) -> None:
    """Bind the terrain's textures (units 1, 2; the fields are on 0, the sky map on 3) and set its
    uniforms."""
    if t.water is not None:
        t.water.use(1)
    if t.photo is not None:
        t.photo.use(2)
    for name, value in (("u_water", 1), ("u_photo", 2), ("u_sky_map", 3), ("u_water_map", t.water_map),
                        ("u_photo_map", t.photo_map), ("u_photo_border_m", t.photo_border_m),
                        ("u_flat_m", FLAT_TOLERANCE_M)):
        setter(prog, name, value)


TERRAIN_VS = """
invariant gl_Position;         // every variant (and the skirts' draws) puts a shared vertex in one place
in vec3 in_pos;
in vec3 in_normal;
in float in_sun;               // the share of the sun's disc the vertex sees (scenes.terrain_shadow)
out vec3 v_world;
// The slope's light and its bare rock, per vertex (Gouraud): the mesh is smooth at its cells'
// scale, and a per-pixel normal costs llvmpipe a sixth of the land's shading.
out vec3 v_light;
out float v_rock;
// Beyond NEAR_DETAIL_M the haze too (TERRAIN_FS without NEAR): the transmittance and the fog's
// light of ``apply_fog`` at the vertex. Interpolating them errs by about T (beta s)^2 / 8 over a
// cell of size s: under one 8-bit step for the far cells in any fog, and the near blocks (large
// cells close to the camera in dense fog would show it) keep the per-pixel law.
out float v_fog_T;
out vec3 v_fog_rgb;
void main() {
    v_world = in_pos;
    vec3 v = in_pos - u_cam_pos;
    float d = max(length(v), 1e-3);
    v_fog_T = exp(-u_beta * d);
    float mu = max(dot(v, u_sun_dir) / d, 0.0);
    float m2 = mu * mu, m4 = m2 * m2;
    v_fog_rgb = (u_fog_rgb + u_sun_rgb * (u_sun_disc * 0.15 * m4 * m4)) * (1.0 - v_fog_T);
    vec3 n = normalize(in_normal);
    // bare rock and scree where the slope is steeper than about 35 degrees
    v_rock = smoothstep(0.12, 0.25, 1.0 - n.z);
    v_light = u_sun_rgb * (max(dot(n, u_sun_dir), 0.0) * in_sun) + u_sky_rgb * (0.5 + 0.5 * n.z);
    gl_Position = u_mvp * vec4(in_pos, 1.0);
}
"""

def fragment_shader(photo: bool, near: bool = True, snow: bool = True, water: int = 0,
                    pixel_fog: bool | None = None) -> str:
    """``TERRAIN_FS`` with the photo, the close-range detail, the snow cover and the water compiled
    in or out (append to ``shaders.COMMON``): not branched on, as llvmpipe runs both sides of a
    branch for every fragment. Snow left out adds exactly nothing (its uniform would zero it); the
    water variants draw only the blocks that may hold water (1: the mask decides per pixel,
    ``TerrainGPU.water_blocks``) or are water all over (2: the land's code compiled out,
    ``TerrainGPU.sea_blocks``). The haze
    is per pixel with ``pixel_fog`` (by default with the close-range detail), else interpolated
    from the vertices (``TERRAIN_VS``; ``choose_levels`` says where that is exact enough)."""
    pixel_fog = near if pixel_fog is None else pixel_fog
    flags = (f"#define PHOTO {int(photo)}\n#define NEAR {int(near)}\n#define SNOW {int(snow)}\n"
             f"#define WATER {int(water)}\n#define PIXEL_FOG {int(pixel_fog)}\n")
    return flags + TERRAIN_FS


TERRAIN_FS = SCENE_OUTPUTS + """
in vec3 v_world;
in vec3 v_light;
in float v_rock;
in float v_fog_T;
in vec3 v_fog_rgb;
uniform sampler2D u_fields;
uniform float u_fields_extent;
uniform float u_snow_cover;
uniform sampler2D u_photo;
uniform vec4 u_photo_map;      // east_min, north_min, east_max, north_max
uniform float u_photo_border_m;
uniform float u_flat_m;
#if WATER
uniform sampler2D u_water;
uniform vec4 u_water_map;      // origin (e, n), 1 / size (e, n)
""" + SKY_MAP_GLSL + """
// Sea and lakes: a dark body, the sky mirrored with Schlick's Fresnel term, and the sun's glint
// from small waves; the waves' slopes average out with range into a wider, dimmer glitter path.
vec3 water_radiance(vec3 vd, float d) {
    // small waves from value noise (compiled only into the program of the blocks that hold water)
    vec2 q = v_world.xy * 0.09;
    float a = value_noise(q), b = value_noise(q.yx * 1.37 + 11.0);
    float amp = 0.12 * (1.0 - smoothstep(300.0, 3000.0, d));
    vec3 n = normalize(vec3((a - 0.5) * amp, (b - 0.5) * amp, 1.0));
    float cosi = clamp(-dot(vd, n), 0.0, 1.0);
    float c5 = 1.0 - cosi;
    float fres = 0.02 + 0.98 * c5 * c5 * c5 * c5 * c5;
    vec3 r = reflect(vd, n);
    r.z = abs(r.z);
    vec3 body = vec3(0.012, 0.030, 0.036) * (u_sun_rgb * max(u_sun_dir.z, 0.0) + u_sky_rgb);
    vec3 h = normalize(u_sun_dir - vd);
    float shin = mix(1500.0, 120.0, smoothstep(200.0, 6000.0, d));
    float spec = pow(max(dot(n, h), 0.0), shin) * (shin + 8.0) * 0.0398;   // 1 / (8 pi)
    vec3 glint = u_sun_rgb * (u_sun_disc * spec * fres) * step(0.0, u_sun_dir.z);
    return body * (1.0 - fres) + sky_map(r) * fres + glint;   // the sky from its map (sky_gl.SkyMap)
}
#endif

void main() {
    vec3 v = v_world - u_cam_pos;
    float d = length(v);
#if WATER
#if WATER == 1
    // the water mask (smoothed, thresholded at 0.5 per pixel: see the module docstring)
    if (texture(u_water, (v_world.xy - u_water_map.xy) * u_water_map.zw).r >= 0.5)
#endif
    {
        o_rgb = vec4(encode(apply_fog(water_radiance(v / d, d), v, d)), 1.0);
        o_id = 13u;
        o_depth = dot(v, u_cam_fwd);
        return;
    }
#endif
#if WATER != 2
    vec2 uv = v_world.xy / u_fields_extent + 0.5;
    uv = 1.0 - abs(mod(uv, 2.0) - 1.0);
    vec4 f = texture(u_fields, uv);
    vec3 albedo = f.rgb;
#if NEAR
    if (d < 900.0) {   // NEAR_DETAIL_M
        float g = value_noise(v_world.xy * 0.45) * 0.6 + value_noise(v_world.xy * 0.11) * 0.4;
        albedo *= mix(0.72 + 0.56 * g, 1.0, smoothstep(400.0, 900.0, d));
    }
#endif
    float rock = v_rock;
    albedo = mix(albedo, vec3(0.13, 0.12, 0.105) * (0.7 + 0.6 * f.a), rock);
    float photo_w = 0.0;
#if PHOTO
    {
        vec2 inside = min(v_world.xy - u_photo_map.xy, u_photo_map.zw - v_world.xy);
        photo_w = smoothstep(0.0, u_photo_border_m, min(inside.x, inside.y));
        if (photo_w > 0.0) {
            vec3 c = texture(u_photo, (v_world.xy - u_photo_map.xy) / (u_photo_map.zw - u_photo_map.xy)).rgb;
            albedo = mix(albedo, c * c * 0.85 + c * c * c * 0.15, photo_w);   // sRGB to linear, roughly
        }
    }
#endif
#if SNOW
    float snow = smoothstep(1.0 - u_snow_cover, 1.0 - u_snow_cover + 0.25, f.a) * step(0.001, u_snow_cover);
    albedo = mix(albedo, vec3(0.80, 0.82, 0.86), snow * (1.0 - rock));
#endif
    vec3 L = albedo * v_light;
    uint id = abs(v_world.z) < u_flat_m ? 1u : 14u;
#if PIXEL_FOG
    o_rgb = vec4(encode(apply_fog(L, v, d)), 1.0);
#else
    o_rgb = vec4(encode(L * v_fog_T + v_fog_rgb), 1.0);
#endif
    o_id = id;
    o_depth = dot(v, u_cam_fwd);
#endif
}
"""
