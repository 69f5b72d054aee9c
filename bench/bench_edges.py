"""Edge-map timing: Structured Forests (OpenCV and our fast path) vs Canny, on one core.

Model: the newest ``vision/models/sf*.yml.gz`` if one exists (a trained forest), otherwise a
random forest of 8 complete trees of depth 13 with 24 edge bins per leaf (timing depends on
tree depth and leaf size, not on what was learnt). Images are
synthetic shapes scenes. Goal: a 320x240 RoI edge map in <= 8 ms median.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from bench.common import Figure, median_time, pin_one_core
from vision.sf import fast, model, synthetic

SIZES = ((320, 240), (640, 480), (1280, 720))
MODELS_DIR = Path(__file__).resolve().parents[1] / "vision" / "models"


def _model() -> tuple[model.Model, str]:
    found = sorted(MODELS_DIR.glob("sf*.yml*"), key=lambda p: p.stat().st_mtime)
    if found:
        return model.load_model(found[-1]), found[-1].name
    rng = np.random.default_rng(0)
    return model.random_model(rng, n_trees=8, depth=13, bins_per_leaf=24), "random 8x depth-13"


def run() -> list[Figure]:
    cv2.setNumThreads(1)
    pin_one_core()
    forest, name = _model()
    figures: list[Figure] = []
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in SIZES:
            rng = np.random.default_rng(w)
            img, _ = synthetic.shapes_scene(rng, h, w)
            grey = cv2.cvtColor((img * 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
            repeat = 15 if w <= 320 else (5 if w <= 640 else 3)
            goal = "<= 8 ms" if w == 320 else ""
            for nte in (1, 2, 4):
                m = forest.with_trees_to_evaluate(nte)
                path = model.save_model(m, Path(tmp) / f"m{nte}.yml")
                model.validate_model(path)  # never hand OpenCV an unchecked file
                sed = cv2.ximgproc.createStructuredEdgeDetection(str(path))
                t_cv = median_time(lambda sed=sed, img=img: sed.detectEdges(img), repeat=repeat)
                figures.append(Figure(f"sf_opencv_{w}x{h}_trees{nte}", t_cv * 1e3, "ms", goal,
                                      f"cv2 detectEdges, model {name}"))
                fd = fast.FastEdgeDetector(m, h, w)
                fd(img)  # compile / warm
                t_fast = median_time(lambda fd=fd, img=img: fd(img), repeat=repeat)
                figures.append(Figure(
                    f"sf_fast_{w}x{h}_trees{nte}", t_fast * 1e3, "ms", goal,
                    f"vision.sf.fast (numba={fast.HAVE_NUMBA}), identical output to OpenCV"))
            getter = cv2.ximgproc.createRFFeatureGetter()
            padded = cv2.copyMakeBorder(img, 8, 8, 8, 8, cv2.BORDER_REFLECT)
            feats = np.zeros(((h + 16) // 2, (w + 16) // 2, 13), np.float32)
            t_feat = median_time(lambda g=getter, p=padded, f=feats: g.getFeatures(
                p, f, 4, 0, 2, 13, 4), repeat=repeat)
            figures.append(Figure(f"sf_features_only_{w}x{h}", t_feat * 1e3, "ms", "",
                                  "cv2 RFFeatureGetter: the floor under any SF variant"))
            t_canny = median_time(lambda g=grey: cv2.Canny(g, 50, 150), repeat=repeat)
            figures.append(Figure(f"canny_{w}x{h}", t_canny * 1e3, "ms", "", "grey uint8"))
    return figures
