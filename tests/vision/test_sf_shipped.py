"""The shipped Structured Forests model (``vision/models/sf_runway.yml.gz``): OpenCV loads it in a
fresh process and answers runway edges strongly and grass texture weakly on a rendered frame of a
held-out airport; numpy inference agrees with OpenCV on it; it is the default of ``--edges sf``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import ndimage

from scenes.types import SurfaceId
from sitl.bridges.renderer import shared_renderer
from sitl.datasets import edges as ED
from vision.edges import DEFAULT_SF_MODEL, EdgeConfig, EdgeDetector
from vision.sf import fast, inference
from vision.sf.model import load_model, validate_model

PAVED = (SurfaceId.RUNWAY, SurfaceId.MARKING)


@pytest.fixture(scope="module")
def crops() -> list[ED.EdgeSample]:
    """RoI crops of a held-out airport, clear and overcast, as the edge stage sees them in flight."""
    cfg = ED.eval_config(frames_per_class=2, airports=("EGHF",), weather=(("clear", 2), ("overcast", 1)),
                         runways_per_airport=1)
    return ED.generate(cfg, shared_renderer())


def _runway_edge_and_grass(seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pixels on a runway/grass boundary, grass pixels at least 8 px from any boundary)."""
    paved, grass = np.isin(seg, PAVED), seg == SurfaceId.GRASS
    edge = np.zeros(seg.shape, bool)
    for a, b in ((paved, grass), (grass, paved)):
        edge[:, :-1] |= a[:, :-1] & b[:, 1:]
        edge[:-1, :] |= a[:-1, :] & b[1:, :]
    any_boundary = np.zeros(seg.shape, bool)
    any_boundary[:, :-1] |= seg[:, :-1] != seg[:, 1:]
    any_boundary[:-1, :] |= seg[:-1, :] != seg[1:, :]
    far = ndimage.distance_transform_edt(~any_boundary) >= 8
    return edge, grass & far


def test_shipped_model_is_small_valid_and_documented() -> None:
    assert DEFAULT_SF_MODEL.is_file()
    assert DEFAULT_SF_MODEL.stat().st_size < 8_000_000
    model = validate_model(DEFAULT_SF_MODEL)
    assert model.n_trees >= 4 and model.options.numberOfTreesToEvaluate == 4
    meta = json.loads(DEFAULT_SF_MODEL.with_name("sf_runway.train.json").read_text())
    trained_on = set(meta["edges_data"]["airports"])
    assert trained_on and not trained_on & set(ED.EVAL_AIRPORTS)
    assert {s["airport"] for s in meta["samples"]} == trained_on


def test_opencv_fresh_process_sees_runway_edges_not_grass(crops: list[ED.EdgeSample], tmp_path: Path) -> None:
    for i, s in enumerate(crops):
        cv2.imwrite(str(tmp_path / f"c{i}.png"), s.image[..., ::-1])
    code = (
        "import sys, cv2, numpy as np\n"
        "sed = cv2.ximgproc.createStructuredEdgeDetection(sys.argv[1])\n"
        "for p in sys.argv[2:]:\n"
        "    rgb = cv2.imread(p)[..., ::-1].astype(np.float32) / 255\n"
        "    np.save(p + '.npy', sed.detectEdges(np.ascontiguousarray(rgb)))\n"
    )
    paths = [str(tmp_path / f"c{i}.png") for i in range(len(crops))]
    res = subprocess.run([sys.executable, "-c", code, str(DEFAULT_SF_MODEL), *paths], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    on_edge, on_grass = [], []
    for s, p in zip(crops, paths, strict=True):
        e = np.load(p + ".npy")
        assert e.shape == s.image.shape[:2]
        edge, grass = _runway_edge_and_grass(s.segmentation)
        assert edge.sum() > 50 and grass.sum() > 200
        on_edge.append(e[edge].mean())
        on_grass.append(e[grass].mean())
    ratio = np.mean(on_edge) / max(np.mean(on_grass), 1e-6)
    assert np.mean(on_edge) > 0.15 and ratio > 4.0, (on_edge, on_grass)


def test_numpy_inference_equals_opencv_on_the_shipped_model(crops: list[ED.EdgeSample]) -> None:
    model = load_model(DEFAULT_SF_MODEL)
    sed = cv2.ximgproc.createStructuredEdgeDetection(str(DEFAULT_SF_MODEL))
    rgb = crops[0].image.astype(np.float32) / 255.0
    ref = sed.detectEdges(rgb)
    assert ref.max() > 0.3
    assert np.array_equal(inference.detect_edges(model, rgb), ref)
    assert np.array_equal(fast.FastEdgeDetector(model, *rgb.shape[:2])(rgb), ref)


def test_shipped_model_is_the_default_for_sf(crops: list[ED.EdgeSample]) -> None:
    cfg = EdgeConfig(method="sf")
    assert cfg.model_path == str(DEFAULT_SF_MODEL)
    s = crops[0]
    edges = EdgeDetector(cfg).detect(np.ascontiguousarray(s.image[..., ::-1]))
    edge, grass = _runway_edge_and_grass(s.segmentation)
    near = ndimage.binary_dilation(edge, iterations=2)
    assert (edges[near] > 0).mean() > 3 * max((edges[grass] > 0).mean(), 0.01)
