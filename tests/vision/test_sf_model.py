"""Model files: written as OpenCV reads them, refused by the validator when malformed, and
numpy inference equal to OpenCV's detectEdges on what it loads."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from skimage import data

from vision.sf import fast, inference
from vision.sf import model as M


@pytest.fixture(scope="module")
def photo() -> np.ndarray:
    return (data.astronaut()[60:181, 40:203] / 255.0).astype(np.float32)  # 121 x 163, odd


@pytest.mark.parametrize("n_trees,n_eval,depth,suffix",
                         [(4, 4, 6, ".yml"), (3, 1, 9, ".yml.gz"), (5, 3, 8, ".yml")])
def test_save_opencv_load_equals_numpy(tmp_path: Path, photo: np.ndarray, n_trees: int,
                                       n_eval: int, depth: int, suffix: str) -> None:
    m = M.random_model(np.random.default_rng(n_trees), n_trees, depth, n_eval)
    path = M.save_model(m, tmp_path / f"m{suffix}")
    back = M.load_model(path)
    for a in ("childs", "feature_ids", "thresholds", "edge_boundaries", "edge_bins"):
        assert np.array_equal(getattr(back, a), getattr(m, a)), a
    assert back.options == m.options
    ref = cv2.ximgproc.createStructuredEdgeDetection(str(path)).detectEdges(photo)
    ours = inference.detect_edges(m, photo)
    assert ref.max() > 0.05  # the model really votes
    assert np.array_equal(ours, ref)
    fd = fast.FastEdgeDetector(m, *photo.shape[:2])
    assert np.array_equal(fd(photo), ref)


def test_only_first_band_votes(tmp_path: Path, photo: np.ndarray) -> None:
    """Dollár's files have 3 bands per node; OpenCV 5.1 votes with band 0 only."""
    rng = np.random.default_rng(7)
    m = M.random_model(rng, 2, 5, 2)
    eb = m.edge_boundaries
    bins, bounds = [], [0]
    for g in range(eb.size - 1):
        bins += list(m.edge_bins[eb[g]:eb[g + 1]])
        bounds.append(len(bins))
        for _ in range(2):  # junk bands that must not vote
            bins += list(rng.integers(0, 256, 4))
            bounds.append(len(bins))
    m3 = dataclasses.replace(m, edge_boundaries=np.array(bounds, np.int32),
                             edge_bins=np.array(bins, np.int32))
    assert m3.n_bands == 3
    path = M.save_model(m3, tmp_path / "m3.yml")
    ref = cv2.ximgproc.createStructuredEdgeDetection(str(path)).detectEdges(photo)
    assert np.array_equal(inference.detect_edges(m3, photo), ref)
    assert np.array_equal(inference.detect_edges(m, photo), ref)


def _good_file(tmp_path: Path) -> tuple[M.Model, str]:
    m = M.random_model(np.random.default_rng(3), 2, 4, 2)
    path = M.save_model(m, tmp_path / "good.yml")
    return m, path.read_text()


def test_validator_rejects_missing_option(tmp_path: Path) -> None:
    _, text = _good_file(tmp_path)
    bad = tmp_path / "missing.yml"
    bad.write_text("\n".join(ln for ln in text.splitlines()
                             if "numberOfTreesToEvaluate" not in ln) + "\n")
    with pytest.raises(M.ModelError, match="numberOfTreesToEvaluate"):
        M.validate_model(bad)


def test_missing_option_really_crashes_opencv(tmp_path: Path) -> None:
    """Why the validator exists: OpenCV dies on this file (SIGFPE), in a child process."""
    _, text = _good_file(tmp_path)
    bad = tmp_path / "missing.yml"
    bad.write_text("\n".join(ln for ln in text.splitlines()
                             if "numberOfTreesToEvaluate" not in ln) + "\n")
    code = ("import cv2, numpy as np, sys; "
            f"d = cv2.ximgproc.createStructuredEdgeDetection({str(bad)!r}); "
            "d.detectEdges(np.random.rand(64, 64, 3).astype(np.float32))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode != 0


def test_validator_rejects_truncated_file(tmp_path: Path) -> None:
    _, text = _good_file(tmp_path)
    bad = tmp_path / "trunc.yml"
    bad.write_text(text[: int(len(text) * 0.6)])
    with pytest.raises(M.ModelError, match=r"truncated|missing top-level|expected"):
        M.validate_model(bad)
    gz = M.save_model(M.random_model(np.random.default_rng(3), 2, 4, 2), tmp_path / "g.yml.gz")
    cut = tmp_path / "cut.yml.gz"
    cut.write_bytes(gz.read_bytes()[: gz.stat().st_size // 2])
    with pytest.raises(M.ModelError, match="truncated"):
        M.validate_model(cut)


def test_validator_rejects_unequal_trees(tmp_path: Path) -> None:
    """Two trees of 7 and 9 nodes concatenated without padding (16 = 2 x 8 divides evenly)."""
    def tree(n_split: int) -> list[int]:
        c = [0] * (2 * n_split + 1)
        for n in range(n_split):
            c[n] = 2 * n + 2
        return c
    childs = tree(3) + tree(4)
    n = len(childs)
    lines = ["%YAML:1.0", "options:"]
    lines += [f"   {k}: {v}" for k, v in dataclasses.asdict(
        M.ForestOptions(numberOfTrees=2, numberOfTreesToEvaluate=2)).items()]
    lines += ["childs:", "   - [ " + ", ".join(map(str, childs)) + " ]",
              "featureIds:", "   - [ " + ", ".join(["5"] * n) + " ]",
              "thresholds:", "   - [ " + ", ".join(["0.5"] * n) + " ]",
              "edgeBoundaries:", "   - [ " + ", ".join(["0"] * (n + 1)) + " ]",
              "edgeBins:", "   - []"]
    bad = tmp_path / "unequal.yml"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(M.ModelError, match=r"childs\[tree 0, node \d+\]"):
        M.validate_model(bad)


def test_validator_rejects_bad_values() -> None:
    m = M.random_model(np.random.default_rng(4), 2, 4, 2)
    with pytest.raises(M.ModelError, match="numberOfTreesToEvaluate = 0"):
        M.validate_model(m.with_trees_to_evaluate(0))
    bins = m.edge_bins.copy()
    bins[3] = 256
    with pytest.raises(M.ModelError, match="edgeBins"):
        M.validate_model(dataclasses.replace(m, edge_bins=bins))
    f = m.feature_ids.copy()
    f[0, 0] = 7228
    with pytest.raises(M.ModelError, match=r"featureIds\[tree 0, node 0\] = 7228"):
        M.validate_model(dataclasses.replace(m, feature_ids=f))
    with pytest.raises(M.ModelError, match="edgeBoundaries"):
        M.validate_model(dataclasses.replace(m, edge_boundaries=m.edge_boundaries[:-3]))
    with pytest.raises(M.ModelError, match="patchSize"):
        M.save_model(dataclasses.replace(m, options=dataclasses.replace(m.options,
                                                                        patchSize=24)), "x.yml")
