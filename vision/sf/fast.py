"""Fast Structured Forests inference for a fixed working size (the landing RoI).

Same arithmetic as OpenCV's ``detectEdges`` (and :func:`vision.sf.inference.detect_edges`), so
the output is identical, but everything that depends only on the model and the image size is
precomputed once: per-node flat feature offsets, per-leaf output offsets of the edge bins, the
tree chosen at every location. Features come from OpenCV's own ``RFFeatureGetter`` (C++,
bit-identical by definition) or from :mod:`vision.sf.features`; traversal and voting run in one
numba kernel (a pure-numpy fallback is used when numba is absent: correct, but slower).
Speed knob: ``n_trees_eval`` (1, 2 or 4 trees per location).
"""

from __future__ import annotations

import cv2
import numpy as np

from vision.sf.features import (
    INNER,
    N_CHANNELS,
    compute_channels,
    feature_lookup,
    pad_image,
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

try:  # numba is optional: the kernel is the fast path, numpy the fallback
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the environment
    HAVE_NUMBA = False

    def njit(*_a, **_k):  # type: ignore[no-redef]
        return lambda f: f


@njit(cache=True, nogil=True)
def _predict_kernel(reg, ss, row_len, gh, gw, step_in, stride, nte, n_trees, n_nodes, nodes,
                    thr, leaf_start, leaf_stop, bin_off, out_w, counts):  # pragma: no cover
    # nodes[g] = (child, offset a, offset b or -1 for a regular feature): one cache line per
    # visited node instead of one per array
    for i in range(gh):
        for j in range(gw):
            base = i * step_in * row_len + j * step_in * 13
            obase = i * stride * out_w + j * stride
            for k in range(nte):
                root = (((i + j) % (2 * nte) + k) % n_trees) * n_nodes
                node = root
                while nodes[node, 0] != 0:
                    if nodes[node, 2] >= 0:
                        v = ss[base + nodes[node, 1]] - ss[base + nodes[node, 2]]
                    else:
                        v = reg[base + nodes[node, 1]]
                    if v < thr[node]:
                        node = root + nodes[node, 0] - 1
                    else:
                        node = root + nodes[node, 0]
                for p in range(leaf_start[node], leaf_stop[node]):
                    counts[obase + bin_off[p]] += 1


class FastEdgeDetector:
    """Edge maps for ``(height, width, 3)`` float32 RGB images of one fixed size.

    ``features``: ``"opencv"`` (``cv2.ximgproc.RFFeatureGetter``) or ``"numpy"``.
    ``__call__(img)`` returns ``(height, width)`` float32, equal to OpenCV's ``detectEdges``
    for the same model with ``numberOfTreesToEvaluate = n_trees_eval``.
    """

    def __init__(self, model: Model, height: int, width: int, n_trees_eval: int | None = None,
                 features: str = "opencv") -> None:
        if n_trees_eval is not None:
            model = model.with_trees_to_evaluate(n_trees_eval)
        validate_model(model)
        if features not in ("opencv", "numpy"):
            raise ValueError(f"features = {features!r}; expected 'opencv' or 'numpy'")
        self.model, self.height, self.width, self.features = model, height, width, features
        o = model.options
        pad = (o.patchSize - o.patchInnerSize) // 2
        self._padded_shape = (height + 2 * pad, width + 2 * pad)
        fh, fw = shrunk_size(*self._padded_shape, o.shrinkNumber)
        self._fshape = (fh, fw, N_CHANNELS)
        self._feat = np.zeros(self._fshape, np.float32)
        self._getter = cv2.ximgproc.createRFFeatureGetter() if features == "opencv" else None
        self.gh, self.gw = patch_grid(fh, fw, model)
        self._k_reg = triangle_kernel(int(np.rint(o.regFeatureSmoothingRadius / o.shrinkNumber)))
        self._r_reg = int(np.rint(o.regFeatureSmoothingRadius / o.shrinkNumber))
        self._r_ss = int(np.rint(o.ssFeatureSmoothingRadius / o.shrinkNumber))
        # per-node flat offsets into a (fh, fw, 13) C-contiguous channel image
        lut = feature_lookup()
        f = model.feature_ids.ravel()
        row_len = fw * N_CHANNELS
        self._row_len = row_len
        off_a = lut.row_a[f] * row_len + lut.col_a[f] * N_CHANNELS + lut.ch[f]
        off_b = lut.row_b[f] * row_len + lut.col_b[f] * N_CHANNELS + lut.ch[f]
        self._nodes = np.stack([model.childs.ravel(), off_a,
                                np.where(lut.is_ss[f], off_b, -1)], axis=1).astype(np.int32)
        self._thr = model.thresholds.ravel().astype(np.float32)
        nb = model.n_bands
        eb = model.edge_boundaries
        self._leaf_start = eb[:-1:nb][: model.childs.size].astype(np.int32)
        self._leaf_stop = eb[1::nb][: model.childs.size].astype(np.int32)
        b = model.edge_bins.astype(np.int64)
        self._bin_off = ((b % INNER) * width + b // INNER).astype(np.int32)
        self._counts = np.zeros(height * width, np.int32)
        nte = o.numberOfTreesToEvaluate
        step = np.float32(2.0) * np.float32(o.stride**2) / np.float32(o.patchInnerSize**2) \
            / np.float32(nte)
        # most votes a pixel can get: every covering location, every tree, once each
        max_votes = ((INNER + o.stride - 1) // o.stride) ** 2 * nte
        self._table = vote_sum_table(step, max_votes)
        if not HAVE_NUMBA:
            ii, jj = np.meshgrid(np.arange(self.gh), np.arange(self.gw), indexing="ij")
            s = o.stride // o.shrinkNumber
            self._np_grid = ((ii * s).ravel(), (jj * s).ravel(), (ii * o.stride).ravel(),
                             (jj * o.stride).ravel(), tree_index(self.gh, self.gw, model))

    def channels(self, img: np.ndarray) -> np.ndarray:
        """The 13 unsmoothed channels ``(fh, fw, 13)`` float32 of ``img``."""
        padded = pad_image(img, self.model.options.patchSize, self.model.options.patchInnerSize)
        if self._getter is None:
            return compute_channels(padded)
        o = self.model.options
        self._getter.getFeatures(padded, self._feat, o.gradientNormalizationRadius,
                                 o.gradientSmoothingRadius, o.shrinkNumber, N_CHANNELS,
                                 o.numberOfGradientOrientations)
        return self._feat

    def __call__(self, img: np.ndarray) -> np.ndarray:
        check_image(img)
        if img.shape[:2] != (self.height, self.width):
            raise ValueError(f"image is {img.shape[:2]}; this detector was built for "
                             f"{(self.height, self.width)}")
        o = self.model.options
        chans = self.channels(img)
        reg = np.ascontiguousarray(triangle_smooth(chans, self._r_reg))
        ss = np.ascontiguousarray(triangle_smooth(chans, self._r_ss))
        if HAVE_NUMBA:
            counts = self._counts
            counts[:] = 0
            _predict_kernel(reg.ravel(), ss.ravel(), self._row_len, self.gh, self.gw,
                            o.stride // o.shrinkNumber, o.stride, o.numberOfTreesToEvaluate,
                            o.numberOfTrees, self.model.n_nodes, self._nodes, self._thr,
                            self._leaf_start,
                            self._leaf_stop, self._bin_off, self.width, counts)
            counts2d = counts.reshape(self.height, self.width)
        else:  # pragma: no cover - environment without numba
            r0, c0, oi, oj, trees = self._np_grid
            counts2d = np.zeros((self.height, self.width), np.int64)
            for k in range(trees.shape[0]):
                leaves = traverse(self.model, reg, ss, trees[k].ravel(), r0, c0)
                counts2d += accumulate_votes(self.model, leaves, oi, oj, self.height,
                                             self.width)
        return triangle_smooth(self._table[counts2d], 1)
