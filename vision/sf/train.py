"""Structured Forests trainer (Dollár & Zitnick 2013/2015), producing OpenCV-loadable models.

Pure: images + segmentations in, :class:`~vision.sf.model.Model` out. Per tree:

1. sample patch locations on the inference grid (every ``stride`` px): positives whose centre
   is within ``pos_radius_px`` of a segment boundary, negatives elsewhere, spread evenly over
   images (``n_pos``/``n_neg`` in total per tree);
2. features: a random ``frac_features`` of the 7228 (regular + self-similarity) ids, computed
   exactly as OpenCV will at run time (:mod:`vision.sf.features`); labels: the 16x16
   segmentation patch under the inner window;
3. grow the tree depth-first: at every node the structured labels are discretised (256 random
   pixel pairs -> "same segment?" bits -> first principal component by power iteration ->
   its sign = 2 classes),
   then the best Gini (or entropy) split over ``sqrt(F)`` random features by exhaustive
   threshold search; split only if gain > 1e-10 with >= ``min_child`` samples each side;
4. leaves keep the segmentation of the sample nearest the node mean (in bit space), merge
   segments of <= 5 px, and store its boundary pixels as edge bins.

Trees train in parallel processes, each from its own child of one ``SeedSequence(seed)``, so
the result does not depend on the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing as mp
import platform
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from vision.sf.evaluate import boundaries
from vision.sf.features import INNER, N_FEATURES, image_channels, patch_features, smooth_channels
from vision.sf.model import ForestOptions, Model, pad_trees, save_model

Tree = tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]


@dataclass(frozen=True)
class TrainConfig:
    """Training options; defaults are Dollár's ``edgesTrain`` v3.01 values where they apply."""

    n_trees: int = 8
    n_trees_eval: int = 4
    n_pos: int = 500_000  # positive patches per tree (over all images)
    n_neg: int = 500_000  # negative patches per tree
    frac_features: float = 0.25  # fraction of the 7228 features each tree may use
    features_per_node: int = 0  # candidates per split; 0 = round(sqrt(features per tree))
    min_child: int = 8
    max_depth: int = 64
    n_pairs: int = 256  # pixel pairs for label discretisation
    split: str = "gini"  # or "entropy"
    pos_radius_px: float = 2.0
    merge_px: int = 5  # leaf segments this small are merged into a neighbour
    pca_rows: int = 1000  # rows used to fit the per-node PCA (projection uses all)
    seed: int = 0
    n_workers: int = 2

    def __post_init__(self) -> None:
        positive = ("n_trees", "n_trees_eval", "min_child", "max_depth", "n_pairs", "pca_rows",
                    "n_workers")
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"TrainConfig.{name} = {getattr(self, name)}; expected >= 1")
        if self.n_trees_eval > self.n_trees:
            raise ValueError(f"TrainConfig.n_trees_eval = {self.n_trees_eval}; expected <= "
                             f"n_trees = {self.n_trees}")
        if self.n_pos < 0 or self.n_neg < 0 or self.n_pos + self.n_neg < 2 * self.min_child:
            raise ValueError(f"TrainConfig.n_pos/n_neg = {self.n_pos}/{self.n_neg}; expected "
                             f">= 0 with a sum >= 2 * min_child")
        if not 0 < self.frac_features <= 1:
            raise ValueError(f"TrainConfig.frac_features = {self.frac_features}; expected (0, 1]")
        if self.split not in ("gini", "entropy"):
            raise ValueError(f"TrainConfig.split = {self.split!r}; expected 'gini' or 'entropy'")

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Build from a dict, refusing unknown keys (a misspelt key is an error, not a no-op)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"TrainConfig: unknown key(s) {unknown}; expected some of "
                             f"{sorted(known)}")
        return cls(**d)


# ------------------------------------------------------------------- data preparation

def _as_float_rgb(img: np.ndarray, i: int) -> np.ndarray:
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"images[{i}] has shape {img.shape}; expected (H, W, 3) RGB")
    if img.dtype == np.uint8:
        return img.astype(np.float32) / np.float32(255)
    return np.ascontiguousarray(img, dtype=np.float32)


def _candidates(seg: np.ndarray, fh: int, fw: int, radius: float) -> tuple[np.ndarray, ...]:
    """Shrunk patch corners ``(r0, c0)`` that fit both the channel image and the label image,
    split into positives and negatives by the distance of the patch centre to a boundary."""
    h, w = seg.shape
    nr = min(fh - 16, (h - INNER) // 2 + 1)
    nc = min(fw - 16, (w - INNER) // 2 + 1)
    if nr <= 0 or nc <= 0:
        raise ValueError(f"segmentation of shape {seg.shape} is smaller than one 16x16 patch")
    dist = ndimage.distance_transform_edt(~boundaries(seg))
    r0, c0 = np.meshgrid(np.arange(nr), np.arange(nc), indexing="ij")
    r0, c0 = r0.ravel(), c0.ravel()
    # inner window of corner (r0, c0) covers label rows 2*r0 .. 2*r0 + 15: centre at +8
    pos = dist[2 * r0 + INNER // 2, 2 * c0 + INNER // 2] < radius
    return r0[pos], c0[pos], r0[~pos], c0[~pos]


_DATA: dict[str, list] = {}


def _init_worker(images: list[np.ndarray], segs: list[np.ndarray]) -> None:
    cv2.setNumThreads(1)  # the pool already uses the cores
    _DATA["images"], _DATA["segs"] = images, segs
    _DATA["chans"] = [None] * len(images)


def _channels(i: int) -> tuple[np.ndarray, np.ndarray]:
    if _DATA["chans"][i] is None:
        _DATA["chans"][i] = smooth_channels(image_channels(_DATA["images"][i]))
    return _DATA["chans"][i]


def _sample(rng: np.random.Generator, cfg: TrainConfig, fids: np.ndarray):
    """Features ``(N, F)`` float32 and label patches ``(N, 16, 16)`` int32 for one tree."""
    n_img = len(_DATA["images"])
    per_pos, per_neg = math.ceil(cfg.n_pos / n_img), math.ceil(cfg.n_neg / n_img)
    xs, ys = [], []
    for i in range(n_img):
        reg, ss = _channels(i)
        seg = _DATA["segs"][i]
        pr, pc, nr_, nc_ = _candidates(seg, reg.shape[0], reg.shape[1], cfg.pos_radius_px)
        take_p = rng.permutation(pr.size)[:per_pos]
        take_n = rng.permutation(nr_.size)[:per_neg]
        r0 = np.concatenate([pr[take_p], nr_[take_n]])
        c0 = np.concatenate([pc[take_p], nc_[take_n]])
        xs.append(patch_features(reg, ss, r0, c0, fids))
        rr = 2 * r0[:, None, None] + np.arange(INNER)[None, :, None]
        cc = 2 * c0[:, None, None] + np.arange(INNER)[None, None, :]
        ys.append(seg[rr, cc].astype(np.int32))
    return np.concatenate(xs), np.concatenate(ys)


# ------------------------------------------------------------------- node operations

def discretize(
    segs: np.ndarray, rng: np.random.Generator, n_pairs: int, pca_rows: int
) -> tuple[np.ndarray | None, int]:
    """Map structured labels to 2 classes.

    ``segs``: ``(n, 16, 16)``. Returns ``(classes (n,) bool or None, representative index)``;
    ``None`` when all patches have the same pair structure (nothing to split on).
    """
    flat = segs.reshape(segs.shape[0], -1)
    p1 = rng.integers(0, flat.shape[1], n_pairs)
    p2 = rng.integers(0, flat.shape[1], n_pairs)
    z = (flat[:, p1] == flat[:, p2]).astype(np.float32)
    z -= z.mean(axis=0)
    z = z[:, np.abs(z).max(axis=0) > 0]
    if z.shape[1] == 0:
        return None, 0
    fit = z if z.shape[0] <= pca_rows else z[rng.choice(z.shape[0], pca_rows, replace=False)]
    # first principal axis by power iteration (a full eigen-decomposition per node dominated
    # training time); with 2 classes only its sign pattern matters
    v = rng.standard_normal(z.shape[1]).astype(np.float32)
    for _ in range(50):
        w = fit.T @ (fit @ v)
        nrm = float(np.linalg.norm(w))
        if nrm == 0.0:
            return None, 0
        w /= nrm
        done = float(np.abs(w - v).max()) < 1e-4
        v = w
        if done:
            break
    # representative: the sample nearest the mean (Dollár measures this in the top-5 PCA
    # space; the full centred bit space is a cheap stand-in)
    rep = int(np.argmin((z * z).sum(axis=1)))
    proj = (z @ v)[:, None]
    cls = proj[:, 0] > 0
    if cls.all() or not cls.any():
        return None, rep
    return cls, rep


def _impurity(c1: np.ndarray, n: np.ndarray, kind: str) -> np.ndarray:
    p = c1 / np.maximum(n, 1)
    if kind == "gini":
        return 1.0 - p * p - (1 - p) * (1 - p)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
    return np.nan_to_num(h)


def best_split(
    x: np.ndarray, cls: np.ndarray, cand: np.ndarray, min_child: int, kind: str
) -> tuple[int, np.float32, float] | None:
    """Exhaustive threshold search over candidate columns.

    ``x``: ``(n, F)`` float32; ``cls``: ``(n,)`` bool; ``cand``: columns to try. Returns
    ``(column, threshold, gain)`` with "left" meaning ``x < threshold``, or None when no split
    leaves ``min_child`` samples on each side with gain > 1e-10.
    """
    n = x.shape[0]
    v = x[:, cand]
    order = np.argsort(v, axis=0, kind="stable")
    vs = np.take_along_axis(v, order, axis=0)
    c1 = np.cumsum(cls[order], axis=0, dtype=np.int64)[:-1]  # class-1 count left of cut i+1
    nl = np.arange(1, n, dtype=np.int64)[:, None]
    nr = n - nl
    tot1 = int(cls.sum())
    parent = float(_impurity(np.array(tot1), np.array(n), kind))
    child = (nl * _impurity(c1, nl, kind) + nr * _impurity(tot1 - c1, nr, kind)) / n
    gain = parent - child
    ok = (vs[1:] > vs[:-1]) & (nl >= min_child) & (nr >= min_child)
    gain = np.where(ok, gain, -np.inf)
    flat = int(np.argmax(gain))
    i, j = divmod(flat, gain.shape[1])
    if not gain[i, j] > 1e-10:
        return None
    lo, hi = vs[i, j], vs[i + 1, j]
    thr = np.float32((np.float64(lo) + np.float64(hi)) / 2)
    if not lo < thr <= hi:  # adjacent floats: keep "lo goes left, hi goes right" exact
        thr = hi
    return int(cand[j]), thr, float(gain[i, j])


def leaf_bins(seg: np.ndarray, merge_px: int) -> np.ndarray:
    """Edge bins (``col * 16 + row``, sorted int32) of a 16x16 leaf segmentation."""
    seg = seg.copy()
    labels, counts = np.unique(seg, return_counts=True)
    small = np.isin(seg, labels[counts <= merge_px])
    if small.any() and not small.all():
        # tiny segments take the label of the nearest pixel of a larger one
        _, (ri, ci) = ndimage.distance_transform_edt(small, return_indices=True)
        seg = seg[ri, ci]
    s = seg.astype(np.float32)
    # np.gradient: central differences inside, one-sided at the border, like gradientMag
    gy, gx = np.gradient(s)
    edge = np.hypot(gx, gy) > 0.01
    rows, cols = np.nonzero(edge)
    return np.sort(cols * INNER + rows).astype(np.int32)


def _grow_tree(
    x: np.ndarray, segs: np.ndarray, fids: np.ndarray, cfg: TrainConfig, rng: np.random.Generator
) -> Tree:
    n_cand = cfg.features_per_node or max(1, round(math.sqrt(fids.size)))
    n_cand = min(n_cand, fids.size)
    childs, feats, thrs, bins = [0], [0], [0.0], [np.zeros(0, np.int32)]
    stack = [(0, np.arange(x.shape[0]), 0)]
    while stack:
        nid, idx, depth = stack.pop()
        cls, rep = discretize(segs[idx], rng, cfg.n_pairs, cfg.pca_rows)
        split = None
        if cls is not None and depth < cfg.max_depth and idx.size >= 2 * cfg.min_child:
            cand = rng.choice(fids.size, n_cand, replace=False)
            split = best_split(x[idx], cls, cand, cfg.min_child, cfg.split)
        if split is None:
            bins[nid] = leaf_bins(segs[idx[rep]], cfg.merge_px)
            continue
        col, thr, _ = split
        left = x[idx, col] < thr
        lid = len(childs)
        childs += [0, 0]
        feats += [0, 0]
        thrs += [0.0, 0.0]
        bins += [np.zeros(0, np.int32)] * 2
        childs[nid], feats[nid], thrs[nid] = lid + 1, int(fids[col]), float(thr)
        stack.append((lid + 1, idx[~left], depth + 1))
        stack.append((lid, idx[left], depth + 1))
    return (np.array(childs, np.int32), np.array(feats, np.int32),
            np.array(thrs, np.float32), bins)


def _train_tree(job: tuple[int, TrainConfig, np.random.SeedSequence]) -> Tree:
    _, cfg, seq = job
    rng = np.random.default_rng(seq)
    n_f = max(1, round(cfg.frac_features * N_FEATURES))
    fids = np.sort(rng.choice(N_FEATURES, n_f, replace=False))
    x, segs = _sample(rng, cfg, fids)
    return _grow_tree(x, segs, fids, cfg, rng)


# ------------------------------------------------------------------- public API

def train(images: list[np.ndarray], segmentations: list[np.ndarray], config: TrainConfig) -> Model:
    """Train a forest.

    ``images``: list of ``(H, W, 3)`` RGB, float32 in [0, 1] or uint8; ``segmentations``: list
    of ``(H, W)`` integer label maps (one id per surface). Returns a validated model whose
    ``numberOfTreesToEvaluate`` is ``config.n_trees_eval``.
    """
    if len(images) != len(segmentations) or not images:
        raise ValueError(f"got {len(images)} images and {len(segmentations)} segmentations; "
                         "expected the same non-zero number")
    imgs = [_as_float_rgb(im, i) for i, im in enumerate(images)]
    segs = []
    for i, (im, sg) in enumerate(zip(imgs, segmentations, strict=True)):
        if sg.shape != im.shape[:2] or not np.issubdtype(sg.dtype, np.integer):
            raise ValueError(f"segmentations[{i}] is {sg.shape} {sg.dtype}; expected integer "
                             f"labels of shape {im.shape[:2]}")
        segs.append(np.ascontiguousarray(sg, dtype=np.int32))
    seqs = np.random.SeedSequence(config.seed).spawn(config.n_trees)
    jobs = [(t, config, seqs[t]) for t in range(config.n_trees)]
    workers = min(config.n_workers, config.n_trees)
    if workers == 1:
        _init_worker(imgs, segs)
        try:
            trees = [_train_tree(j) for j in jobs]
        finally:
            _DATA.clear()
    else:
        # spawn, not fork: forking a process with OpenCV's thread pool alive is not safe
        with mp.get_context("spawn").Pool(workers, _init_worker, (imgs, segs)) as pool:
            trees = pool.map(_train_tree, jobs, chunksize=1)
    opts = ForestOptions(numberOfTrees=config.n_trees,
                         numberOfTreesToEvaluate=config.n_trees_eval)
    return pad_trees(trees, opts)


def data_manifest(
    images: list[np.ndarray], segmentations: list[np.ndarray], names: list[str] | None = None
) -> list[dict]:
    """One entry per training pair: name, shape, label count and content hashes."""
    out = []
    for i, (im, sg) in enumerate(zip(images, segmentations, strict=True)):
        out.append({
            "name": names[i] if names else f"#{i}",
            "shape": list(im.shape),
            "dtype": str(im.dtype),
            "n_labels": int(np.unique(sg).size),
            "image_sha256": hashlib.sha256(np.ascontiguousarray(im).tobytes()).hexdigest(),
            "seg_sha256": hashlib.sha256(np.ascontiguousarray(sg).tobytes()).hexdigest(),
        })
    return out


def train_and_save(
    images: list[np.ndarray], segmentations: list[np.ndarray], config: TrainConfig,
    path: str | Path, names: list[str] | None = None,
) -> Model:
    """Train, write the model (``.yml``/``.yml.gz``) and ``<model>.train.json`` beside it with
    the config (including the seed), the data manifest, versions and the wall time."""
    t0 = time.perf_counter()
    model = train(images, segmentations, config)
    elapsed = time.perf_counter() - t0
    path = Path(path)
    save_model(model, path)
    meta = {
        "config": asdict(config),
        "seed": config.seed,
        "data": data_manifest(images, segmentations, names),
        "n_nodes_per_tree": model.n_nodes,
        "train_seconds": round(elapsed, 3),
        "versions": {"python": platform.python_version(), "numpy": np.__version__,
                     "opencv": cv2.__version__},
    }
    meta_path = path.with_name(path.name.split(".")[0] + ".train.json")
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    return model
