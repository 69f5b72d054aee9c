"""Trainer: deterministic per seed (whatever the worker count), OpenCV loads what it writes,
and the learnt forest beats a random one on held-out synthetic scenes."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from vision.sf import evaluate, fast, inference, synthetic
from vision.sf import model as M
from vision.sf import train as T

TINY = dict(n_trees=2, n_trees_eval=2, n_pos=2500, n_neg=2500, seed=11)


@pytest.fixture(scope="module")
def train_set() -> tuple[list[np.ndarray], list[np.ndarray]]:
    return synthetic.shapes_dataset(seed=0, n=12)


@pytest.fixture(scope="module")
def trained(train_set) -> M.Model:
    return T.train(*train_set, T.TrainConfig(**TINY, n_workers=2))


def _same(a: M.Model, b: M.Model) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in
               ("childs", "feature_ids", "thresholds", "edge_boundaries", "edge_bins"))


def test_deterministic_across_worker_counts(train_set, trained: M.Model) -> None:
    again = T.train(*train_set, T.TrainConfig(**TINY, n_workers=1))
    assert _same(trained, again)
    other = T.train(*train_set, T.TrainConfig(**{**TINY, "seed": 12}, n_workers=1))
    assert not _same(trained, other)


def test_trained_tree_is_real(trained: M.Model) -> None:
    M.validate_model(trained)
    assert trained.n_trees == 2 and trained.options.numberOfTreesToEvaluate == 2
    split = trained.childs != 0
    assert split.sum(axis=1).min() >= 20  # both trees actually grew
    assert trained.edge_bins.size > 0
    # self-similarity features are used as well as regular ones
    assert (trained.feature_ids[split] >= 3328).any() and (trained.feature_ids[split] < 3328).any()


def test_opencv_agrees_and_trained_beats_random(tmp_path: Path, trained: M.Model) -> None:
    path = M.save_model(trained, tmp_path / "sf.yml.gz")
    M.validate_model(path)
    sed = cv2.ximgproc.createStructuredEdgeDetection(str(path))
    images, segs = synthetic.shapes_dataset(seed=99, n=4)  # held out
    rnd = M.random_model(np.random.default_rng(0), 2, 8, 2)
    maps_trained, maps_random = [], []
    for im in images:
        ref = sed.detectEdges(im)
        assert np.array_equal(inference.detect_edges(trained, im), ref)
        assert np.array_equal(fast.FastEdgeDetector(trained, *im.shape[:2])(im), ref)
        maps_trained.append(ref)
        maps_random.append(inference.detect_edges(rnd, im))
    f_trained = evaluate.evaluate_edge_maps(maps_trained, segs).ods_f
    f_random = evaluate.evaluate_edge_maps(maps_random, segs).ods_f
    assert f_trained > f_random + 0.2, (f_trained, f_random)
    assert f_trained > 0.55


def test_train_and_save_writes_manifest(tmp_path: Path, train_set) -> None:
    imgs, segs = train_set[0][:3], train_set[1][:3]
    cfg = T.TrainConfig(n_trees=1, n_trees_eval=1, n_pos=300, n_neg=300, seed=5, n_workers=1)
    path = tmp_path / "m.yml.gz"
    model = T.train_and_save(imgs, segs, cfg, path, names=["a", "b", "c"])
    meta = json.loads((tmp_path / "m.train.json").read_text())
    assert meta["seed"] == 5 and meta["config"]["n_pos"] == 300
    assert [d["name"] for d in meta["data"]] == ["a", "b", "c"]
    assert meta["data"][0]["seg_sha256"] == T.data_manifest(imgs, segs)[0]["seg_sha256"]
    assert _same(M.load_model(path), model)


def test_config_refuses_bad_values() -> None:
    with pytest.raises(ValueError, match="unknown key"):
        T.TrainConfig.from_dict({"n_tres": 4})
    with pytest.raises(ValueError, match="n_trees_eval"):
        T.TrainConfig(n_trees=2, n_trees_eval=4)
    with pytest.raises(ValueError, match="split"):
        T.TrainConfig(split="variance")
    with pytest.raises(ValueError, match="segmentations"):
        T.train([np.zeros((40, 40, 3), np.float32)], [np.zeros((40, 41), np.int32)],
                T.TrainConfig(n_trees=1, n_trees_eval=1, n_pos=10, n_neg=10))


def test_discretize_separates_structures() -> None:
    """Patches split left/right vs top/bottom must land in different classes."""
    rng = np.random.default_rng(0)
    vert = np.zeros((20, 16, 16), np.int32)
    vert[:, :, 8:] = 1
    horiz = np.zeros((20, 16, 16), np.int32)
    horiz[:, 8:, :] = 1
    cls, _ = T.discretize(np.concatenate([vert, horiz]), rng, 256, 1000)
    assert cls is not None
    assert len(set(cls[:20])) == 1 and len(set(cls[20:])) == 1 and cls[0] != cls[20]
    assert T.discretize(vert, rng, 256, 1000)[0] is None  # one structure: nothing to split


def test_leaf_bins_mark_boundary() -> None:
    seg = np.zeros((16, 16), np.int32)
    seg[:, 8:] = 1
    seg[0, 0] = 5  # a 1-px segment: merged away
    bins = T.leaf_bins(seg, 5)
    cols, rows = bins // 16, bins % 16
    assert set(cols) == {7, 8} and len(bins) == 32 and set(rows) == set(range(16))
