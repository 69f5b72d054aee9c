"""Levels of detail of the terrain mesh (``scenes.terrain``), chosen block by block for each frame.

The mesh is a structured grid in the landing runway's frame, drawn in blocks of ``BLOCK_QUADS`` ×
``BLOCK_QUADS`` quads. Each block can be drawn at 25 levels: every ``sa``-th grid line along the
runway's axis and every ``sr``-th across it (``LOD_STEPS`` each, the block's last line always
kept). The two steps are chosen apart because an approach camera sees the far ground at a grazing
angle: there a cell's along-axis extent shrinks to under a pixel on the screen while its across
extent stays tens of pixels, and llvmpipe shades such slivers in whole 2 × 2 quads, mostly empty
(the valley of ``bench.bench_render`` shaded four times its pixels). A valley wall that runs
along the approach changes little along it: it can lose its along lines and keep its across ones.

A block takes the coarsest level (fewest triangles) at which, at the block's nearest point,

- its ground's height error against the full grid (at each grid vertex, the level's triangle
  over the same ground point) projects under ``LOD_PIXELS``, and
- its shading (the direct sun's share on each vertex and the bare-rock weight, both per vertex in
  ``terrain.TERRAIN_VS``) errs by under ``LOD_SHADE`` once dimmed by the haze in front.

Level (1, 1) is always allowed, and it is the only one for a block whose ground crosses the
airfield's level (``flat_m``): the truth tells the flat airfield (GRASS) from the hills (TERRAIN)
by the drawn height, and on a gentle slope a coarser level would move that line far.

The haze is interpolated from the vertices where that errs by under ``LOD_FOG`` at the chosen
level (``vertex_fog_ok``), and computed per pixel elsewhere (``terrain.draw_terrain``): cheaper
than the finer level the block would otherwise need.

Neighbouring blocks at different levels would leave cracks where their shared edge's vertices
differ, and even blocks at one level leave single pixels through where their shared edge is drawn
in two calls (llvmpipe's vertex paths differ in the last bit between a draw that clips triangles
at the near plane and one that does not). So every block edge carries two skirts, vertical strips
hanging from the edge with both faces out: a deep one, as deep as two levels' edges can part
there, drawn where the neighbour keeps another set of the edge's vertices, and a shallow one drawn
where the neighbour is merely drawn in another call (``plan_draws``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BLOCK_QUADS = 16
LOD_STEPS = (1, 2, 4, 8, 16)
LEVELS = tuple((sa, sr) for sa in LOD_STEPS for sr in LOD_STEPS)  # level index: ka * 5 + kr
LOD_PIXELS = 0.5
LOD_SHADE = 0.02
LOD_FOG = 1.0 / 255.0
SHALLOW, DEEP = 0, 1  # the two skirts of each block edge (build_mesh)
SKIRT_MARGIN_M = 0.1  # skirts reach this much below the widest gap (an unbent edge's T-junctions still leave
# rounding gaps in the rasteriser: every edge carries one)
_KA = np.array([LOD_STEPS.index(sa) for sa, _ in LEVELS])
_KR = np.array([LOD_STEPS.index(sr) for _, sr in LEVELS])
# preference among the allowed levels: fewest triangles, then coarser along the axis
_SCORE = _KA + _KR + 0.1 * _KA


@dataclass(frozen=True)
class TerrainMesh:
    """The mesh with its levels. ``vertices`` (N, 6) float32: ENU position, unit normal, the
    grid's ``grid_vertices`` first (line ``i`` along, ``j`` across at ``i * shape[1] + j``), then
    the skirts' (copies of ``skirt_parent``, lowered); ``indices`` (M,) int32; ``blocks`` (K, 8):
    first index and count of the block at full detail, ENU box min (3), max (3), skirts included;
    ``spans`` (K, 4): the block's first and last line along, first and last across; ``ranges``
    (L, K, 2): first index and count of each block's surface at each level of ``LEVELS``;
    ``skirt_ranges`` (2, 5, K, 4, 2): of the shallow and deep skirt (``SHALLOW``, ``DEEP``) on each
    edge (0, 1: the first and last along line, whose vertices follow the across step; 2, 3: the
    first and last across line, the along step) at each step index; ``neighbours`` (K, 4) the
    block across each edge (-1: none); ``position_error`` (L, K) metres; ``cell_m`` (L, K) the
    longest cell edge or diagonal."""

    vertices: np.ndarray
    indices: np.ndarray
    blocks: np.ndarray
    spans: np.ndarray
    ranges: np.ndarray
    skirt_ranges: np.ndarray
    neighbours: np.ndarray
    position_error: np.ndarray
    cell_m: np.ndarray
    along: np.ndarray  # (na,) the along lines' positions, metres
    across: np.ndarray  # (nr,) the across lines' positions on an unfanned row, metres
    shape: tuple[int, int]
    grid_vertices: int
    skirt_parent: np.ndarray
    mixed: np.ndarray  # (K,) bool: the block's ground crosses the airfield's level (full detail only)


def lines(lo: int, hi: int, step: int) -> np.ndarray:
    """Grid lines lo..hi every ``step``, always with hi."""
    return np.unique(np.append(np.arange(lo, hi, step), hi))


def level_triangles(la: np.ndarray, lr: np.ndarray, nr: int) -> np.ndarray:
    """(T, 3) vertex indices of the quads between the along lines ``la`` and across lines ``lr``,
    two triangles each, wound as the full grid's."""
    a0, r0 = np.meshgrid(la[:-1], lr[:-1], indexing="ij")
    a1, r1 = np.meshgrid(la[1:], lr[1:], indexing="ij")
    p00, p10, p11, p01 = a0 * nr + r0, a1 * nr + r0, a1 * nr + r1, a0 * nr + r1
    return np.stack([p00, p10, p11, p00, p11, p01], axis=-1).reshape(-1, 3)


def _shape_groups(spans: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """Blocks grouped by their size in quads (along, across): most share one."""
    size = np.column_stack([spans[:, 1] - spans[:, 0], spans[:, 3] - spans[:, 2]])
    return {tuple(int(v) for v in s): np.flatnonzero((size == s).all(axis=1)) for s in np.unique(size, axis=0)}


def _edge_deviation(p: np.ndarray, keep: np.ndarray) -> tuple[float, float]:
    """How far the edge through points ``p`` (n, 3) strays from the chords between its points
    ``keep``: the largest sideways (horizontal, off the chord's line) and up-or-down distance."""
    side, up = 0.0, 0.0
    for k0, k1 in zip(keep[:-1], keep[1:], strict=False):
        if k1 - k0 < 2:
            continue
        a, b, q = p[k0], p[k1], p[k0 + 1:k1]
        d = b[:2] - a[:2]
        n2 = float(d @ d)
        u = np.clip((q[:, :2] - a[:2]) @ d / n2, 0.0, 1.0) if n2 > 0 else np.zeros(len(q))
        on = a + u[:, None] * (b - a)
        side = max(side, float(np.linalg.norm(q[:, :2] - on[:, :2], axis=1).max()))
        up = max(up, float(np.abs(q[:, 2] - on[:, 2]).max()))
    return side, up


def level_fit_error(mesh: TerrainMesh, values: np.ndarray) -> np.ndarray:
    """(L, K): the largest |value - the level's interpolation of it| over each block's grid
    vertices, for per-vertex ``values`` (N_grid,): each vertex is located in the level's triangle
    over it on the ground (east, north), and the value interpolated there, as the GPU draws it."""
    values = np.asarray(values, np.float64)
    xy = mesh.vertices[:mesh.grid_vertices, :2].astype(np.float64)
    nr = mesh.shape[1]
    out = np.zeros((len(LEVELS), len(mesh.spans)))
    for (ha, hr), group in _shape_groups(mesh.spans).items():
        a0, r0 = mesh.spans[group, 0][:, None], mesh.spans[group, 2][:, None]  # (G, 1)
        ia, ir = (v.ravel() for v in np.meshgrid(np.arange(ha + 1), np.arange(hr + 1), indexing="ij"))
        vid = (a0 + ia) * nr + (r0 + ir)  # (G, R)
        p = xy[vid]
        for li, (sa, sr) in enumerate(LEVELS):
            la, lr = lines(0, ha, sa), lines(0, hr, sr)
            ka = np.clip(np.searchsorted(la, ia, side="right") - 1, 0, max(len(la) - 2, 0))
            kr = np.clip(np.searchsorted(lr, ir, side="right") - 1, 0, max(len(lr) - 2, 0))
            A0, A1, R0, R1 = a0 + la[ka], a0 + la[ka + 1], r0 + lr[kr], r0 + lr[kr + 1]
            c00, c10, c11, c01 = (a * nr + r for a, r in ((A0, R0), (A1, R0), (A1, R1), (A0, R1)))
            # the split of level_triangles: (p00, p10, p11) and (p00, p11, p01)
            w1 = _barycentric(p, xy[c00], xy[c10], xy[c11])
            w2 = _barycentric(p, xy[c00], xy[c11], xy[c01])
            m1, m2 = w1.min(axis=-1), w2.min(axis=-1)
            first = m1 >= m2  # the triangle the vertex lies in (or nearer to)
            w = np.where(first[..., None], w1, w2)
            corners = np.where(first[..., None], np.stack([c00, c10, c11], -1), np.stack([c00, c11, c01], -1))
            flat = ~np.isfinite(np.maximum(m1, m2))  # both triangles of zero area (cells clipped at the
            w = np.where(flat[..., None], 0.0, w)    # ground's edge): nothing is drawn there
            fit = (w * values[corners]).sum(-1)
            out[li, group] = np.where(flat, 0.0, np.abs(values[vid] - fit)).max(axis=1)
    return out


def _barycentric(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(..., 3) barycentric weights of the points ``p`` (..., 2) in the triangles (a, b, c); a
    degenerate triangle gives -inf weights (never chosen)."""
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (v0 * v0).sum(-1), (v0 * v1).sum(-1), (v1 * v1).sum(-1)
    d20, d21 = (v2 * v0).sum(-1), (v2 * v1).sum(-1)
    den = d00 * d11 - d01 * d01
    ok = np.abs(den) > 1e-9 * np.maximum(d00 * d11, 1e-30)
    den = np.where(ok, den, 1.0)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    out = np.stack([1.0 - v - w, v, w], axis=-1)
    return np.where(ok[..., None], out, -np.inf)


def build_mesh(verts: np.ndarray, shape: tuple[int, int], along: np.ndarray, across: np.ndarray,
               flat_m: float) -> TerrainMesh:
    """The grid's vertices ``verts`` (na * nr, 6) in blocks with their levels and skirts; ground
    within ``flat_m`` of z = 0 is the airfield's level (see the module docstring)."""
    na, nr = shape
    z = verts[:, 2].astype(np.float64)
    pos = verts[:, :3].astype(np.float64)
    edges_a = list(range(0, na - 1, BLOCK_QUADS)) + [na - 1]
    edges_r = list(range(0, nr - 1, BLOCK_QUADS)) + [nr - 1]
    spans = np.array([(a0, a1, r0, r1) for a0, a1 in zip(edges_a, edges_a[1:], strict=False)
                      for r0, r1 in zip(edges_r, edges_r[1:], strict=False)], np.int64)
    n_blocks = len(spans)
    # skirts on every block edge (0, 1 follow the across step, 2, 3 the along step), two each: a
    # deep one where the neighbour keeps another step (two steps' polylines part by at most twice
    # the worst step's error), a shallow one for the rasteriser's rounding between two calls
    skirt_parent: list[np.ndarray] = []
    skirt_depth: list[np.ndarray] = []  # each skirt vertex's offset from its parent (E, N, U)
    # per block: (kind, edge) -> (the edge's grid vertices, its first skirt vertex)
    block_skirts: list[dict[tuple[int, int], tuple[np.ndarray, int]]] = []
    n_skirt = 0
    for a0, a1, r0, r1 in spans:
        skirts = {}
        ids = (np.arange(a0, a1 + 1)[:, None] * nr + np.arange(r0, r1 + 1)).ravel()
        centre = pos[ids, :2].mean(axis=0)
        for e, edge in enumerate((a0 * nr + np.arange(r0, r1 + 1), a1 * nr + np.arange(r0, r1 + 1),
                                  np.arange(a0, a1 + 1) * nr + r0, np.arange(a0, a1 + 1) * nr + r1)):
            p = pos[edge]
            side, up = 0.0, 0.0  # the widest sideways and up-or-down gap of any step from the full edge
            for step in LOD_STEPS[1:]:
                dxy, dz = _edge_deviation(p, lines(0, len(edge) - 1, step))
                side, up = max(side, dxy), max(up, dz)
            tangent = p[-1, :2] - p[0, :2]
            out = np.array([tangent[1], -tangent[0]]) / max(float(np.linalg.norm(tangent)), 1e-9)
            if out @ (p[len(p) // 2, :2] - centre) < 0:
                out = -out
            # two levels' edges part by at most twice the worst step's: the deep skirt reaches that
            # far down and out (a flange under the neighbour, at most 1 out for 2 down so that a
            # steep slope falling away outwards still covers it); the shallow one only the margin
            wide = 2.0 * side + SKIRT_MARGIN_M
            for kind, (down, sideways) in ((SHALLOW, (SKIRT_MARGIN_M, SKIRT_MARGIN_M / 2)),
                                           (DEEP, (max(2.0 * up + SKIRT_MARGIN_M, 2.0 * wide), wide))):
                skirts[kind, e] = (edge, len(verts) + n_skirt)
                skirt_parent.append(edge)
                skirt_depth.append(np.tile([sideways * out[0], sideways * out[1], -down], (len(edge), 1)))
                n_skirt += len(edge)
        block_skirts.append(skirts)
    parent = np.concatenate(skirt_parent)
    skirt_v = verts[parent].copy()
    skirt_v[:, :3] += np.concatenate(skirt_depth).astype(np.float32)
    all_verts = np.concatenate([verts, skirt_v]).astype("f4")
    # index buffer: every block's surface, level by level; then the skirts, step by step
    chunks, first = [], 0
    ranges = np.zeros((len(LEVELS), n_blocks, 2), np.int64)
    cell_m = np.zeros((len(LEVELS), n_blocks))
    for li, (sa, sr) in enumerate(LEVELS):
        for b, (a0, a1, r0, r1) in enumerate(spans):
            tri = level_triangles(lines(a0, a1, sa), lines(r0, r1, sr), nr)
            e = pos[tri] - pos[np.roll(tri, 1, axis=1)]
            cell_m[li, b] = np.linalg.norm(e, axis=-1).max()
            chunks.append(tri.ravel())
            ranges[li, b] = (first, tri.size)
            first += tri.size
    skirt_ranges = np.zeros((2, len(LOD_STEPS), n_blocks, 4, 2), np.int64)
    for k, step in enumerate(LOD_STEPS):
        for b in range(n_blocks):
            for (kind, e), (edge, s0) in block_skirts[b].items():
                keep = lines(0, len(edge) - 1, step)
                top, bottom = edge[keep], s0 + keep
                p, q, pb, qb = top[:-1], top[1:], bottom[:-1], bottom[1:]
                idx = np.stack([p, q, qb, p, qb, pb], axis=-1).ravel()  # drawn with culling off: both faces
                chunks.append(idx)
                skirt_ranges[kind, k, b, e] = (first, len(idx))
                first += len(idx)
    lo, hi = np.zeros((n_blocks, 3)), np.zeros((n_blocks, 3))
    for b, (a0, a1, r0, r1) in enumerate(spans):
        box = pos[(np.arange(a0, a1 + 1)[:, None] * nr + np.arange(r0, r1 + 1)[None, :]).ravel()]
        lo[b], hi[b] = box.min(axis=0), box.max(axis=0)
        for edge, s0 in block_skirts[b].values():
            lo[b, 2] = min(lo[b, 2], float(all_verts[s0:s0 + len(edge), 2].min()))
    neighbours = np.full((n_blocks, 4), -1, np.int64)
    n_ab, n_rb = len(edges_a) - 1, len(edges_r) - 1
    for b in range(n_blocks):
        ia, ir = divmod(b, n_rb)
        for e, (ja, jr) in enumerate(((ia - 1, ir), (ia + 1, ir), (ia, ir - 1), (ia, ir + 1))):
            if 0 <= ja < n_ab and 0 <= jr < n_rb:
                neighbours[b, e] = ja * n_rb + jr
    blocks = np.column_stack([ranges[0, :, 0], ranges[0, :, 1], lo, hi]).astype(np.float64)
    side = np.where(z >= flat_m, 1, np.where(z <= -flat_m, -1, 0))  # above, at, below the airfield's level
    mixed = np.array([len(np.unique(side[(np.arange(a0, a1 + 1)[:, None] * nr + np.arange(r0, r1 + 1)).ravel()])) > 1
                      for a0, a1, r0, r1 in spans])
    mesh = TerrainMesh(all_verts, np.concatenate(chunks).astype("i4"), blocks, spans, ranges, skirt_ranges,
                       neighbours, np.zeros((len(LEVELS), n_blocks)), cell_m, np.asarray(along, np.float64),
                       np.asarray(across, np.float64), (na, nr), len(verts), parent.astype(np.int64), mixed)
    object.__setattr__(mesh, "position_error", level_fit_error(mesh, z))
    return mesh


def shading_error(mesh: TerrainMesh, sun_seen: np.ndarray, sun_dir: np.ndarray) -> np.ndarray:
    """(L, K): the larger of each level's error in the direct sun's share (the vertex's cosine
    times ``sun_seen``, its share of the disc) and in the bare-rock weight (``TERRAIN_VS``), as
    fractions of full light and of full rock."""
    n = mesh.vertices[:mesh.grid_vertices, 3:6].astype(np.float64)
    sun = np.asarray(sun_dir, np.float64) / np.linalg.norm(sun_dir)
    lit = np.maximum(n @ sun, 0.0) * sun_seen if sun[2] > 0 else np.zeros(len(n))
    t = np.clip((1.0 - n[:, 2] - 0.12) / 0.13, 0.0, 1.0)
    rock = t * t * (3 - 2 * t)
    return np.maximum(level_fit_error(mesh, lit), level_fit_error(mesh, rock))


def block_distance(blocks: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(K,) metres from ``eye`` to the nearest point of each block's box (0 inside it)."""
    gap = np.maximum(np.maximum(blocks[:, 2:5] - eye, eye - blocks[:, 5:8]), 0.0)
    return np.linalg.norm(gap, axis=1)


def vertex_fog_ok(mesh: TerrainMesh, distance_m: np.ndarray, beta_per_m: float) -> np.ndarray:
    """(L, K): the haze interpolated from the vertices errs by under ``LOD_FOG`` over each level's
    cells, the block's nearest point ``distance_m`` (d) from the eye. Over a cell of size s the
    transmittance T = exp(-beta r) (r the range, whose curvature is at most 1 / d) has a second
    derivative of at most T(d) beta (beta + 1 / d), so a linear blend of its vertices' values errs
    by at most T(d) beta (beta + 1 / d) s^2 / 8: near the eye the range's own bend dominates."""
    d = distance_m
    return np.exp(-beta_per_m * d) * beta_per_m * (beta_per_m + 1.0 / d) * mesh.cell_m ** 2 / 8.0 <= LOD_FOG


def choose_levels(mesh: TerrainMesh, eye: np.ndarray, focal_px: float, beta_per_m: float,
                  shade_error: np.ndarray | None = None, distance_m: np.ndarray | None = None) -> np.ndarray:
    """(K,) each block's level (an index into ``LEVELS``) for a view from ``eye`` with focal
    length ``focal_px``, by the rules of the module docstring (``distance_m``: the blocks'
    ``block_distance`` from ``eye``, when the caller has it)."""
    d = np.maximum(block_distance(mesh.blocks, eye) if distance_m is None else distance_m, 1.0)
    ok = mesh.position_error * focal_px <= LOD_PIXELS * d
    if shade_error is not None:
        ok &= shade_error * np.exp(-beta_per_m * d) <= LOD_SHADE
    ok[1:, mesh.mixed] = False
    ok[0] = True
    return np.where(ok, _SCORE[:, None], -1.0).argmax(axis=0)


def _merged(pairs: np.ndarray) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Consecutive (first, count) pairs merged where one ends at the next's first; and for each
    pair the index of the merged range it went into (empty pairs: -1)."""
    ranges: list[tuple[int, int]] = []
    into = np.full(len(pairs), -1, np.int64)
    for i, (first, count) in enumerate(pairs.tolist()):
        if count == 0:
            continue
        if ranges and ranges[-1][0] + ranges[-1][1] == first:
            ranges[-1] = (ranges[-1][0], ranges[-1][1] + count)
        else:
            ranges.append((first, count))
        into[i] = len(ranges) - 1
    return ranges, into


def plan_draws(mesh: TerrainMesh, level: np.ndarray, group: np.ndarray
               ) -> dict[int, tuple[list[tuple[int, int]], list[tuple[int, int]]]]:
    """The draw calls of a frame, in drawing order: for each ``group`` (the program a block is
    drawn with, bits as in ``terrain.draw_terrain``; -1: not drawn), the (first, count) index
    ranges of its blocks at their ``level``, the finest levels first (the nearest ground: the
    depth test then skips what it hides), neighbours merged into one call; and the ranges of the
    skirts of every edge whose neighbour is drawn in another call: deep where the two keep
    different vertices of the edge, shallow where they keep the same (see the module docstring).
    The skirts are one-sided strips: draw them with face culling off."""
    call = np.full(len(level), -1, np.int64)  # the draw call (over all groups) of each block's surface
    plan: dict[int, tuple[list[tuple[int, int]], list[tuple[int, int]]]] = {}
    n_calls = 0
    # groups with the close-range bit (4) first: the nearest ground, so the depth test skips what
    # it hides further on; then by the rest of the bits (per-pixel haze, bit 1, on the widest cells)
    for g in sorted(np.unique(group[group >= 0]).tolist(), key=lambda g: (-(g & 4), g)):
        blocks = np.flatnonzero(group == g)
        blocks = blocks[np.argsort(_SCORE[level[blocks]], kind="stable")]
        ranges, into = _merged(mesh.ranges[level[blocks], blocks])
        call[blocks] = np.where(into >= 0, into + n_calls, -1)
        n_calls += len(ranges)
        plan[g] = (ranges, [])
    nb = mesh.neighbours
    other = np.maximum(nb, 0)
    ka, kr = _KA[level], _KR[level]
    step = np.column_stack([kr, kr, ka, ka])  # the step that picks each edge's vertices
    apart = (nb >= 0) & (call[:, None] >= 0) & (call[other] >= 0) & (call[other] != call[:, None])
    deep = step != step[other, [1, 0, 3, 2]]
    b, e = np.nonzero(apart)
    if len(b):
        pairs = mesh.skirt_ranges[np.where(deep[b, e], DEEP, SHALLOW), step[b, e], b, e]
        for g in np.unique(group[b]).tolist():
            plan[g][1].extend(_merged(pairs[group[b] == g])[0])
    return plan
