"""Structured Forests inference in numpy, reproducing ``StructuredEdgeDetection.detectEdges``.

:func:`detect_edges` is the reference: same features (:mod:`vision.sf.features`), same patch
grid, same tree-per-location rule and the same float32 vote arithmetic, so its output equals
OpenCV's bit for bit. :class:`FastEdgeDetector` (in :mod:`vision.sf.fast`) is the speed path.

Grid: with ``(fh, fw)`` the shrunk channel size, there are ``gh = ceil((fh*shrink - 32) /
stride)`` by ``gw`` patch locations; location ``(i, j)`` reads the shrunk patch at
``(i*stride/shrink, j*stride/shrink)`` and votes into output pixels ``(i*stride + row,
j*stride + col)``, row, col < 16, with trees ``((i + j) % (2*nTreesEval) + k) % nTrees``.
"""

from __future__ import annotations

import numpy as np

from vision.sf.features import (
    INNER,
    feature_lookup,
    image_channels,
    smooth_channels,
    triangle_smooth,
)
from vision.sf.model import Model


def check_image(img: np.ndarray) -> None:
    """OpenCV asserts CV_32FC3; we fail the same inputs, with a message that says why."""
    if img.dtype != np.float32 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) float32 RGB in [0, 1], got shape {img.shape} "
                         f"dtype {img.dtype}")


def patch_grid(fh: int, fw: int, model: Model) -> tuple[int, int]:
    """Number of patch locations ``(gh, gw)`` for a ``(fh, fw)`` shrunk channel image."""
    o = model.options
    gh = -(-(fh * o.shrinkNumber - o.patchSize) // o.stride)
    gw = -(-(fw * o.shrinkNumber - o.patchSize) // o.stride)
    return max(gh, 0), max(gw, 0)


def tree_index(gh: int, gw: int, model: Model) -> np.ndarray:
    """Tree evaluated at each location for each k: ``(nTreesEval, gh, gw)`` int."""
    o = model.options
    nte = o.numberOfTreesToEvaluate
    ij = np.add.outer(np.arange(gh), np.arange(gw)) % (2 * nte)
    return np.stack([(ij + k) % o.numberOfTrees for k in range(nte)])


def traverse(
    model: Model, reg: np.ndarray, ss: np.ndarray, trees: np.ndarray, r0: np.ndarray,
    c0: np.ndarray,
) -> np.ndarray:
    """Leaf reached by each sample, vectorised over samples.

    ``reg``, ``ss``: ``(h, w, 13)``; ``trees``, ``r0``, ``c0``: ``(P,)`` int (tree and shrunk
    patch corner per sample). Returns ``(P,)`` global node indices ``tree * n_nodes + leaf``.
    """
    lut = feature_lookup()
    nn = model.n_nodes
    childs = model.childs.ravel()
    fids = model.feature_ids.ravel()
    thrs = model.thresholds.ravel()
    node = trees.astype(np.int64) * nn
    base = node.copy()
    act = np.flatnonzero(childs[node] != 0)
    while act.size:
        g = node[act]
        fid = fids[g]
        ch = lut.ch[fid]
        ra, ca = r0[act] + lut.row_a[fid], c0[act] + lut.col_a[fid]
        val = reg[ra, ca, ch]
        sel = lut.is_ss[fid]
        if sel.any():
            s = np.flatnonzero(sel)
            fs = fid[s]
            val[s] = ss[ra[s], ca[s], ch[s]] - ss[r0[act[s]] + lut.row_b[fs],
                                                  c0[act[s]] + lut.col_b[fs], ch[s]]
        kid = childs[g]
        node[act] = base[act] + np.where(val < thrs[g], kid - 1, kid)
        act = act[childs[node[act]] != 0]
    return node


def vote_sum_table(step: np.float32, n: int) -> np.ndarray:
    """``table[c]`` = float32 value after adding ``step`` c times in sequence, as OpenCV does.

    All votes at a pixel are the same ``step``, so the float32 total depends only on the count
    and the accumulation order does not matter. ``(n + 1,)`` float32.
    """
    out = np.zeros(n + 1, np.float32)
    if n:
        out[1:] = np.add.accumulate(np.full(n, step, np.float32), dtype=np.float32)
    return out


def accumulate_votes(
    model: Model, leaves: np.ndarray, oi: np.ndarray, oj: np.ndarray, height: int, width: int
) -> np.ndarray:
    """Vote counts: leaf ``leaves[p]`` adds 1 at ``(oi[p] + row, oj[p] + col)`` for each of its
    bins. ``leaves``, ``oi``, ``oj``: ``(P,)``. Returns ``(height, width)`` int64 counts."""
    eb, bins = model.edge_boundaries, model.edge_bins
    nb = model.n_bands  # only the first band votes (OpenCV 5.1 behaviour)
    start, stop = eb[leaves * nb], eb[leaves * nb + 1]
    lens = (stop - start).astype(np.int64)
    total = int(lens.sum())
    if total == 0:
        return np.zeros((height, width), np.int64)
    owner = np.repeat(np.arange(leaves.size), lens)
    # position of each vote inside its leaf's bin range
    within = np.arange(total) - np.repeat(np.cumsum(lens) - lens, lens)
    b = bins[np.repeat(start, lens) + within]
    rows = oi[owner] + b % INNER
    cols = oj[owner] + b // INNER
    return np.bincount(rows * width + cols, minlength=height * width).reshape(height, width)


def detect_edges(model: Model, img: np.ndarray) -> np.ndarray:
    """Edge map of ``img`` exactly as OpenCV's ``detectEdges`` computes it.

    ``img``: ``(H, W, 3)`` float32 RGB in [0, 1]. Returns ``(H, W)`` float32 (0..2 with
    defaults; not clipped, like OpenCV).
    """
    check_image(img)
    o = model.options
    h, w = img.shape[:2]
    chans = image_channels(img)
    reg, ss = smooth_channels(chans, o.regFeatureSmoothingRadius, o.ssFeatureSmoothingRadius,
                              o.shrinkNumber)
    gh, gw = patch_grid(chans.shape[0], chans.shape[1], model)
    nte = o.numberOfTreesToEvaluate
    ii, jj = np.meshgrid(np.arange(gh), np.arange(gw), indexing="ij")
    r0 = (ii * o.stride // o.shrinkNumber).ravel()
    c0 = (jj * o.stride // o.shrinkNumber).ravel()
    trees = tree_index(gh, gw, model).reshape(nte, -1)
    counts = np.zeros((h, w), np.int64)
    for k in range(nte):
        leaves = traverse(model, reg, ss, trees[k], r0, c0)
        counts += accumulate_votes(model, leaves, (ii * o.stride).ravel(),
                                   (jj * o.stride).ravel(), h, w)
    step = np.float32(2.0) * np.float32(o.stride**2) / np.float32(o.patchInnerSize**2) \
        / np.float32(nte)
    edges = vote_sum_table(step, int(counts.max(initial=0)))[counts]
    return triangle_smooth(edges, 1)
