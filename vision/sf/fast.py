"""Fast Structured Forests inference: OpenCV's ``detectEdges``, bit for bit, in a few ms.

Same arithmetic as OpenCV's ``StructuredEdgeDetection.detectEdges`` (and
:func:`vision.sf.inference.detect_edges`), so the output is identical, but organised for speed:

- features (``features="numba"``, the default): the scalar loops of OpenCV's ``getFeatures``
  (RGB -> LUV, the gradient magnitude / orientation loop, the normalisation and orientation
  histogram) are numba kernels (:mod:`vision.sf._fast_kernels`) that repeat the C++ float32
  arithmetic operation by operation; the SIMD steps whose rounding depends on OpenCV's build
  (``resize``, ``sepFilter2D``, ``copyMakeBorder``) are OpenCV's own calls. The resize of the LUV
  image to half size is done once (OpenCV does it twice, for the shrunk L, U, V channels and for
  the half-scale gradient, with the same size and interpolation). ``"opencv"`` takes the channels
  from ``cv2.ximgproc.RFFeatureGetter``, ``"numpy"`` from :mod:`vision.sf.features` (both slower).
- regular and self-similarity smoothed channels are written by ``sepFilter2D`` into one buffer
  whose row stride is fixed by the detector's capacity, so every node's feature offset (and every
  leaf bin's output offset) is precomputed once for any image up to that size;
- nodes are packed 16 bytes each (left child, offset a, offset b, threshold): one cache line per
  visited node; only the trees that ``numberOfTreesToEvaluate`` selects are ever touched;
- traversals of several locations are interleaved (``lanes``), so their cache misses overlap;
  votes are integer counts, turned into OpenCV's float32 sums by a table (every vote adds the
  same step, so the float32 total depends only on the count);
- a ``region`` (``__call__(img, region, grow)``) limits the forest to the locations whose votes
  reach it: the map is then exact there only, for a caller that keeps only those pixels
  (:meth:`FastEdgeDetector.nms` takes the same ``region``);
- buffers are allocated once for the capacity (grown if a larger image comes): no allocation
  per call apart from the returned map. A detector is therefore not thread-safe: one per thread.

:meth:`FastEdgeDetector.orientation` and :meth:`FastEdgeDetector.nms` reproduce
``computeOrientation`` and ``edgesNms`` the same way (OpenCV's ``sepFilter2D`` / ``Sobel``, numba
for the per-pixel loops, in the C++'s float32 / double arithmetic); ``nms`` computes the
orientation only at the pixels it examines and can skip those below a threshold (``gate``).

Without numba, features come from OpenCV and traversal from the numpy reference (correct,
slower). Speed knob: ``n_trees_eval`` (1, 2 or 4 trees per location).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision import _numba
from vision.sf import _fast_kernels as K
from vision.sf.features import (
    INNER,
    N_CHANNELS,
    _luv_table,
    compute_channels,
    feature_lookup,
    shrunk_size,
    triangle_kernel,
    triangle_smooth,
)
from vision.sf.inference import (
    accumulate_votes,
    check_image,
    patch_grid,
    traverse,
    tree_index,
    vote_sum_table,
)
from vision.sf.model import Model, validate_model

HAVE_NUMBA = _numba.HAVE_NUMBA

__all__ = ["HAVE_NUMBA", "FastEdgeDetector"]

_N_ORIENT = 4  # the validator enforces the 13-channel layout: 3 + 2 * (1 + 4)


_NO_ORIENTATION = np.zeros((0, 0), np.float32)
_NO_REGION = np.zeros((0, 0), np.uint8)


def _check_edge_map(edges: np.ndarray) -> np.ndarray:
    if edges.dtype != np.float32 or edges.ndim != 2 or min(edges.shape) < 2:
        raise ValueError(f"expected an (H, W) float32 edge map with H, W >= 2, got shape {edges.shape} "
                         f"dtype {edges.dtype}")
    return np.ascontiguousarray(edges)


def _reflect_pad(img: np.ndarray, pad: int, dst: np.ndarray) -> np.ndarray:
    return cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_REFLECT, dst=dst)


def _smooth_into(src: np.ndarray, radius: int, dst: np.ndarray) -> np.ndarray:
    """OpenCV's ``imsmooth`` (triangle filter, ``sepFilter2D``, default border) into ``dst``."""
    if radius == 0:
        dst[...] = src
        return dst
    k = triangle_kernel(radius)
    out = cv2.sepFilter2D(src, -1, k, k, dst=dst)
    if out is not dst and not np.shares_memory(out, dst):  # pragma: no cover - cv2 reallocated
        dst[...] = out.reshape(dst.shape)
    return dst


def _resize_into(src: np.ndarray, height: int, width: int, dst: np.ndarray) -> np.ndarray:
    """``features._imresize`` (OpenCV's ``imresize``) into ``dst`` ``(height, width[, C])``."""
    if src.shape[:2] == (height, width):
        dst[...] = src.reshape(dst.shape)
        return dst
    interp = cv2.INTER_AREA if (width < src.shape[1] and height < src.shape[0]) else cv2.INTER_LINEAR
    out = cv2.resize(src, (width, height), dst=dst, interpolation=interp)
    if out is not dst and not np.shares_memory(out, dst):  # pragma: no cover - cv2 reallocated
        dst[...] = out.reshape(dst.shape)
    return dst


def _max_bin_multiplicity(bins: np.ndarray, starts: np.ndarray, stops: np.ndarray) -> int:
    """Most times one bin occurs in one leaf's list (1 for every sane model): bounds the count of
    votes a pixel can get, hence the size of the vote table."""
    lens = stops - starts
    total = int(lens.sum())
    if total == 0:
        return 1
    owner = np.repeat(np.arange(starts.size), lens)
    idx = np.repeat(starts, lens) + (np.arange(total) - np.repeat(np.cumsum(lens) - lens, lens))
    b = bins[idx].astype(np.int64)
    same_leaf = owner[1:] == owner[:-1]
    if not (np.diff(b)[same_leaf] <= 0).any():  # strictly increasing inside every leaf
        return 1
    return int(np.unique(owner * INNER * INNER + b, return_counts=True)[1].max())


@dataclass
class _Workspace:
    """Buffers for images up to ``(height, width)``; every per-call array is a view of these."""

    height: int
    width: int
    flat: dict[str, np.ndarray]
    feat: np.ndarray  # (fh, 2, fw, 13): row r holds the regular channels, then the ss channels
    counts: np.ndarray  # (height, width) int32, all zero between calls
    leaves: np.ndarray

    def view(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        n = math.prod(shape)  # not np.prod: a dozen views a call, numpy's reduction costs ~20 us each
        return self.flat[name][:n].reshape(shape)


class FastEdgeDetector:
    """Edge maps of ``(H, W, 3)`` float32 RGB images in [0, 1], equal to OpenCV's ``detectEdges``
    for the same model with ``numberOfTreesToEvaluate = n_trees_eval``.

    ``height``, ``width``: the working size buffers are allocated for (any image up to it runs
    without allocating; a larger one grows the buffers once). ``features``: ``"numba"`` (default
    when numba is installed), ``"opencv"`` (``cv2.ximgproc.RFFeatureGetter``) or ``"numpy"``.
    ``lanes``: traversals in flight at a time (speed only; the output does not depend on it).
    ``__call__(img)`` returns ``(H, W)`` float32.
    """

    def __init__(self, model: Model, height: int = 240, width: int = 320, n_trees_eval: int | None = None,
                 features: str | None = None, lanes: int = 8) -> None:
        if n_trees_eval is not None:
            model = model.with_trees_to_evaluate(n_trees_eval)
        validate_model(model)
        if features is None:
            features = "numba" if HAVE_NUMBA else "opencv"
        if features not in ("numba", "opencv", "numpy"):
            raise ValueError(f"features = {features!r}; expected 'numba', 'opencv' or 'numpy'")
        if features == "numba" and not HAVE_NUMBA:
            raise ValueError("features='numba' needs numba, which is not installed")
        if lanes < 1:
            raise ValueError(f"lanes = {lanes}; expected >= 1")
        self.model, self.features, self.lanes = model, features, int(lanes)
        o = model.options
        self.n_trees_eval = o.numberOfTreesToEvaluate
        self._pad = (o.patchSize - o.patchInnerSize) // 2
        self._r_reg = int(np.rint(o.regFeatureSmoothingRadius / o.shrinkNumber))
        self._r_ss = int(np.rint(o.ssFeatureSmoothingRadius / o.shrinkNumber))
        self._getter = cv2.ximgproc.createRFFeatureGetter() if features == "opencv" else None
        self._luv_table = _luv_table()
        self._k1 = triangle_kernel(1)
        nte = o.numberOfTreesToEvaluate
        step = np.float32(2.0) * np.float32(o.stride**2) / np.float32(o.patchInnerSize**2) / np.float32(nte)
        # most votes a pixel can get: every covering location, every tree, each bin of its leaf
        nb = model.n_bands
        starts = model.edge_boundaries[:-1:nb][: model.childs.size].astype(np.int64)
        stops = model.edge_boundaries[1::nb][: model.childs.size].astype(np.int64)
        self._leaf_start, self._leaf_stop = starts, stops
        dup = _max_bin_multiplicity(model.edge_bins, starts, stops)
        max_votes = ((INNER + o.stride - 1) // o.stride) ** 2 * nte * dup
        self._table = vote_sum_table(step, max_votes)
        self._nodes: np.ndarray | None = None
        self._nodes_fw = -1
        self._bin_off: np.ndarray | None = None
        self._bin_w = -1
        self._ws: _Workspace | None = None
        self._nms_buf: tuple[np.ndarray, ...] | None = None
        self.height, self.width = int(height), int(width)
        self._workspace(self.height, self.width)

    # ------------------------------------------------------------------ set-up

    def _shapes(self, h: int, w: int) -> tuple[tuple[int, int], tuple[int, int]]:
        hp, wp = h + 2 * self._pad, w + 2 * self._pad
        return (hp, wp), shrunk_size(hp, wp, self.model.options.shrinkNumber)

    def _workspace(self, h: int, w: int) -> _Workspace:
        ws = self._ws
        if ws is not None and h <= ws.height and w <= ws.width:
            return ws
        if ws is not None:
            h, w = max(h, ws.height), max(w, ws.width)
        (hp, wp), _ = self._shapes(h, w)
        fh, fw = (hp + 1) // 2 + 1, (wp + 1) // 2 + 1  # >= any shrunk size up to (h, w)
        hh, hw = (hp + 1) // 2, (wp + 1) // 2
        gh, gw = patch_grid(fh, fw, self.model)
        f32 = np.float32
        flat = {
            "rgb": np.empty(hp * wp * 3, f32), "luv": np.empty(hp * wp * 3, f32),
            "gsm": np.empty(hp * wp * 3, f32), "mag1": np.empty(hp * wp, f32),
            "bins1": np.empty(hp * wp, np.int8), "sm1": np.empty(hp * wp, f32),
            "nmag1": np.empty(hp * wp, f32), "hist1": np.empty(hh * hw * _N_ORIENT, f32),
            "luvp": np.empty(hp * wp * 3, f32), "luv_s": np.empty(fh * fw * 3, f32),
            "luvp_s": np.empty(fh * fw * 3, f32), "gsm_s": np.empty(fh * fw * 3, f32),
            "mag05": np.empty(fh * fw, f32), "bins05": np.empty(fh * fw, np.int8),
            "sm05": np.empty(fh * fw, f32), "chans": np.empty(fh * fw * N_CHANNELS, f32),
            "tmp_s": np.empty(fh * fw * _N_ORIENT, f32),
            "tmp_k": np.empty(wp, np.int32), "tmp_u": np.empty(wp, f32), "tmp_v": np.empty(wp, f32),
        }
        self._ws = _Workspace(h, w, flat, np.zeros((fh, 2, fw, N_CHANNELS), f32),
                              np.zeros((h, w), np.int32),
                              np.empty(max(gh, 1) * max(gw, 1) * self.n_trees_eval, np.int32))
        self._build_tables(fw, w)
        return self._ws

    def _build_tables(self, feat_w: int, out_w: int) -> None:
        """Packed nodes for a channel buffer of row stride ``feat_w`` pixels and bin offsets for
        a count buffer of row stride ``out_w``."""
        m = self.model
        if feat_w != self._nodes_fw:
            lut = feature_lookup()
            f = m.feature_ids.ravel()
            c = m.childs.ravel().astype(np.int64)
            row = 2 * feat_w * N_CHANNELS  # one shrunk row: regular part, then ss part
            part = feat_w * N_CHANNELS
            is_ss = lut.is_ss[f]
            off_a = lut.row_a[f] * row + np.where(is_ss, part, 0) + lut.col_a[f] * N_CHANNELS + lut.ch[f]
            off_b = lut.row_b[f] * row + part + lut.col_b[f] * N_CHANNELS + lut.ch[f]
            leaf = c == 0
            tree_base = (np.arange(c.size) // m.n_nodes) * m.n_nodes
            nodes = np.empty((c.size, 4), np.int32)
            nodes[:, 0] = np.where(leaf, -1, tree_base + c - 1)
            nodes[:, 1] = np.where(leaf, self._leaf_start, off_a)
            nodes[:, 2] = np.where(leaf, self._leaf_stop, np.where(is_ss, off_b, -1))
            nodes[:, 3] = m.thresholds.ravel().astype(np.float32).view(np.int32)
            self._nodes, self._nodes_fw = nodes, feat_w
            self._thr = nodes.view(np.float32)[:, 3]
        if out_w != self._bin_w:
            b = m.edge_bins.astype(np.int64)
            self._bin_off = ((b % INNER) * out_w + b // INNER).astype(np.int32)
            self._bin_w = out_w

    # ------------------------------------------------------------------ features

    def channels(self, img: np.ndarray) -> np.ndarray:
        """The 13 unsmoothed channels ``(fh, fw, 13)`` float32 of ``img`` (a view into the
        detector's buffers: copy it to keep it past the next call)."""
        check_image(img)
        h, w = img.shape[:2]
        ws = self._workspace(h, w)
        (hp, wp), (sh, sw) = self._shapes(h, w)
        padded = _reflect_pad(img, self._pad, ws.view("rgb", (hp, wp, 3)))
        chans = ws.view("chans", (sh, sw, N_CHANNELS))
        if self.features == "numpy":
            chans[...] = compute_channels(padded)
            return chans
        o = self.model.options
        if self.features == "opencv":
            feat = np.zeros((sh, sw, N_CHANNELS), np.float32)
            self._getter.getFeatures(padded, feat, o.gradientNormalizationRadius, o.gradientSmoothingRadius,
                                     o.shrinkNumber, N_CHANNELS, o.numberOfGradientOrientations)
            chans[...] = feat
            return chans
        gsr, gnr = o.gradientSmoothingRadius, o.gradientNormalizationRadius
        planes = ws.view("luvp", (3, hp, wp))
        K.rgb2luv(padded, self._luv_table, planes, ws.flat["tmp_k"], ws.flat["tmp_u"], ws.flat["tmp_v"])
        luv = ws.view("luv", (hp, wp, 3))
        out = cv2.merge([planes[0], planes[1], planes[2]], dst=luv)
        if out is not luv and not np.shares_memory(out, luv):  # pragma: no cover - cv2 reallocated
            luv[...] = out
        luv_s = _resize_into(luv, sh, sw, ws.view("luv_s", (sh, sw, 3)))
        planes_s = ws.view("luvp_s", (3, sh, sw))
        K.deinterleave3(luv_s, planes_s, chans, 0)  # L, U, V channels
        # scale 1: histogram cells of 2 px
        if gsr:
            K.deinterleave3(_smooth_into(luv, gsr, ws.view("gsm", (hp, wp, 3))), planes, chans, -1)
        mag = ws.view("mag1", (hp, wp))
        bins = ws.view("bins1", (hp, wp))
        K.gradient(planes, mag, bins, _N_ORIENT)
        sm = _smooth_into(mag, gnr, ws.view("sm1", (hp, wp))) if gnr else mag
        nmag = ws.view("nmag1", (hp, wp))
        hh, hw = -(-hp // 2), -(-wp // 2)
        if (hh, hw) == (sh, sw):
            K.normalise_hist(mag, sm, bins, 2, _N_ORIENT, nmag, 0, chans, 4)
        else:
            hist = ws.view("hist1", (hh, hw, _N_ORIENT))
            K.normalise_hist(mag, sm, bins, 2, _N_ORIENT, nmag, 0, hist, 0)
            chans[:, :, 4:8] = _resize_into(hist, sh, sw, ws.view("tmp_s", (sh, sw, _N_ORIENT)))
        chans[:, :, 3] = _resize_into(nmag, sh, sw, ws.view("tmp_s", (sh, sw)))
        # scale 0.5: OpenCV resizes the LUV image to round(size / 2) again, exactly as above
        if gsr:
            K.deinterleave3(_smooth_into(luv_s, gsr, ws.view("gsm_s", (sh, sw, 3))), planes_s, chans, -1)
        mag = ws.view("mag05", (sh, sw))
        bins = ws.view("bins05", (sh, sw))
        K.gradient(planes_s, mag, bins, _N_ORIENT)
        sm = _smooth_into(mag, gnr, ws.view("sm05", (sh, sw))) if gnr else mag
        K.normalise_hist(mag, sm, bins, 1, _N_ORIENT, mag, 8, chans, 9)
        return chans

    # ------------------------------------------------------------------ inference

    def locations(self, region: np.ndarray, grow: int = 0) -> np.ndarray:
        """``(gh, gw)`` uint8, 1 at the patch locations whose votes reach a pixel within ``grow + 1`` px
        (either axis) of one set in ``region`` (``(H, W)``, nonzero = needed), for an image of that
        size: location ``(i, j)`` votes into rows ``stride i .. stride i + inner - 1`` and columns
        ``stride j .. stride j + inner - 1`` of the vote map, which a 1-px triangle filter then
        smooths into the edge map (the extra 1 px)."""
        h, w = region.shape
        o = self.model.options
        _, (sh, sw) = self._shapes(h, w)
        gh, gw = patch_grid(sh, sw, self.model)
        if gh == 0 or gw == 0:
            return np.zeros((gh, gw), np.uint8)
        inner, st = o.patchInnerSize, o.stride
        # any(region[y - g : y + inner + g, x - g : x + inner + g]) at every (y, x), g = grow + 1: a
        # max filter anchored at (g, g), read at the locations' corners
        g = int(grow) + 1
        k = inner + 2 * g
        hit = cv2.dilate((region != 0).view(np.uint8), np.ones((k, k), np.uint8), anchor=(g, g),
                         borderType=cv2.BORDER_CONSTANT, borderValue=0)
        if (gh - 1) * st < h and (gw - 1) * st < w:
            need = hit[: gh * st : st, : gw * st : st]
        else:  # pragma: no cover - the grid stays inside the image for OpenCV's patch geometry
            need = hit[np.ix_(np.minimum(np.arange(gh) * st, h - 1), np.minimum(np.arange(gw) * st, w - 1))]
        return np.ascontiguousarray(need != 0).view(np.uint8)

    def __call__(self, img: np.ndarray, region: np.ndarray | None = None, grow: int = 0) -> np.ndarray:
        """The edge map of ``img``; with ``region`` (``(H, W)``, nonzero where needed) the forest
        runs only at the locations whose votes reach those pixels or the ones within ``grow`` px
        of them (either axis; :meth:`locations`): the map is then exact (the same bits as without
        ``region``) there, and lower (fewer votes) or 0 elsewhere. A filter's output on a pixel
        depends only on the pixels under its kernel there, so the final smoothing keeps the bits
        of every pixel whose neighbourhood is exact."""
        chans = self.channels(img)
        h, w = img.shape[:2]
        o = self.model.options
        ws = self._ws
        sh, sw = chans.shape[:2]
        gh, gw = patch_grid(sh, sw, self.model)
        if not HAVE_NUMBA:  # pragma: no cover - environment without numba
            return self._numpy_inference(chans, h, w, gh, gw)
        _smooth_into(chans, self._r_reg, ws.feat[:sh, 0, :sw, :])
        _smooth_into(chans, self._r_ss, ws.feat[:sh, 1, :sw, :])
        nte = o.numberOfTreesToEvaluate
        edges = np.empty((h, w), np.float32)
        counts = ws.counts[:h, :w]
        if gh > 0 and gw > 0:
            s = o.stride // o.shrinkNumber
            fw_cap = ws.feat.shape[2]
            row = 2 * fw_cap * N_CHANNELS
            leaves = ws.leaves[: gh * gw * nte]
            if region is None:
                K.traverse(ws.feat.reshape(-1), self._nodes, self._thr, gh, gw, s * row, s * N_CHANNELS, nte,
                           o.numberOfTrees, self.model.n_nodes, leaves, self.lanes)
                K.vote(leaves, self._nodes, gh, gw, nte, o.stride * ws.counts.shape[1], o.stride, self._bin_off,
                       ws.counts.reshape(-1))
            else:
                if region.shape != (h, w):
                    raise ValueError(f"region is {region.shape}, the image {(h, w)}")
                need = self.locations(region, grow)
                K.traverse_grid(ws.feat.reshape(-1), self._nodes, self._thr, need, s * row, s * N_CHANNELS,
                                nte, o.numberOfTrees, self.model.n_nodes, leaves, self.lanes)
                K.vote_grid(leaves, self._nodes, need, nte, o.stride * ws.counts.shape[1], o.stride,
                            self._bin_off, ws.counts.reshape(-1))
        K.counts_to_edges(counts, self._table, edges)
        return cv2.sepFilter2D(edges, -1, self._k1, self._k1)

    # ------------------------------------------------------------------ orientation and NMS

    def _orientation_sobels(self, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``computeOrientation``'s smoothing and its three Sobel images (OpenCV's own calls)."""
        e = triangle_smooth(edges, self.model.options.gradientNormalizationRadius)
        return cv2.Sobel(e, -1, 2, 0), cv2.Sobel(e, -1, 1, 1), cv2.Sobel(e, -1, 0, 2)

    def orientation(self, edges: np.ndarray) -> np.ndarray:
        """``StructuredEdgeDetection.computeOrientation(edges)``, same bits: ``(H, W)`` float32
        in [0, pi)."""
        edges = _check_edge_map(edges)
        out = np.empty_like(edges)
        K.orientation(*self._orientation_sobels(edges), out)
        return out

    def nms(self, edges: np.ndarray, r: int = 2, s: int = 0, m: float = 1.0, gate: float | None = None,
            orientation: np.ndarray | None = None, region: np.ndarray | None = None) -> np.ndarray:
        """``edgesNms(edges, computeOrientation(edges), r, s, m)``, same bits, with the orientation
        computed only where NMS reads it (``orientation``: use that one instead, as
        ``edgesNms(edges, orientation, ...)`` does).

        ``gate``: only pixels whose edge value exceeds it are examined, the others come out 0;
        thresholding the result at any ``t >= gate`` then gives exactly what thresholding the full
        map gives (a pixel's NMS value is its edge value or 0, times a boundary factor <= 1), at a
        fraction of the cost. None: the full map.

        ``region`` (``(H, W)`` uint8 or bool, nonzero where wanted): only those pixels are examined
        and written, the others come out 0. The result there is the full map's when ``edges`` is
        exact on ``region`` grown by :meth:`nms_reach` px (what NMS and the orientation read).
        """
        edges = _check_edge_map(edges)
        h, w = edges.shape
        if orientation is None:
            o_img, sobels = _NO_ORIENTATION, self._orientation_sobels(edges)
        else:
            o_img = _check_edge_map(orientation)
            if o_img.shape != edges.shape:
                raise ValueError(f"orientation is {o_img.shape}, edges {edges.shape}")
            sobels = (o_img, o_img, o_img)
        g = np.float32(-1.0) if gate is None or gate < 0 else np.float32(gate)
        n_px = h * w
        if self._nms_buf is None or self._nms_buf[0].size < n_px:
            self._nms_buf = (np.empty(n_px, np.int32), np.empty(n_px, np.int32), np.empty(n_px, np.float32),
                             np.empty(n_px, np.float32), np.empty(n_px, np.bool_))
        xs, ys, cs, sn, keep = self._nms_buf
        sel = _NO_REGION
        if region is not None:
            if region.shape != edges.shape:
                raise ValueError(f"region is {region.shape}, edges {edges.shape}")
            sel = np.ascontiguousarray(region != 0).view(np.uint8)
        n = K.nms_prepare(edges, sel, o_img, *sobels, g, xs, ys, cs, sn)
        K.nms_suppress(edges, n, xs, ys, cs, sn, int(r), np.float32(m), keep)
        out = np.empty_like(edges)
        K.nms_write(edges, sel, g, n, xs, ys, keep, out)
        s = min(int(s), w // 2, h // 2)  # OpenCV clamps to half the transposed image's sides
        for x in range(max(s, 0)):  # boundary suppression, in OpenCV's order (columns, then rows)
            f = np.float32(x) / np.float32(s)
            out[:, x] *= f
            out[:, w - 1 - x] *= f
        for y in range(max(s, 0)):
            f = np.float32(y) / np.float32(s)
            out[y, :] *= f
            out[h - 1 - y, :] *= f
        return out

    def nms_reach(self, r: int = 2) -> int:
        """How far (px, either axis) :meth:`nms` with radius ``r`` reads the edge map around a pixel:
        its neighbours up to ``r`` px along the orientation, interpolated (``r + 1``), and the
        orientation's triangle smoothing and 3x3 Sobel (``gradientNormalizationRadius + 1``)."""
        return max(int(r) + 1, self.model.options.gradientNormalizationRadius + 1)

    def _numpy_inference(self, chans: np.ndarray, h: int, w: int, gh: int,
                         gw: int) -> np.ndarray:  # pragma: no cover - environment without numba
        o = self.model.options
        reg = np.ascontiguousarray(triangle_smooth(chans, self._r_reg))
        ss = np.ascontiguousarray(triangle_smooth(chans, self._r_ss))
        ii, jj = np.meshgrid(np.arange(gh), np.arange(gw), indexing="ij")
        s = o.stride // o.shrinkNumber
        trees = tree_index(gh, gw, self.model)
        counts = np.zeros((h, w), np.int64)
        for k in range(trees.shape[0]):
            leaves = traverse(self.model, reg, ss, trees[k].ravel(), (ii * s).ravel(), (jj * s).ravel())
            counts += accumulate_votes(self.model, leaves, (ii * o.stride).ravel(), (jj * o.stride).ravel(), h, w)
        return triangle_smooth(self._table[counts], 1)
