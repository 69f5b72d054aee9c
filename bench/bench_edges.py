"""Edge-map timing on one core: Structured Forests (OpenCV and our fast path) vs Canny.

Model: the newest ``vision/models/sf*.yml.gz`` (the shipped forest), otherwise a random forest of
8 complete trees of depth 13 with 24 edge bins per leaf (timing depends on tree depth and leaf
size, not on what was learnt). Image: one rendered approach frame of a held-out airport (clear
weather, 1280x720, as ``eval-edges`` times on), resized to each size; a synthetic shapes scene if
the renderer is unavailable (many more edges: about 80 % of its pixels exceed the 0.1 threshold,
so the gated NMS figures are then pessimistic). For every size and 1, 2, 4 trees evaluated:

- ``sf_opencv_*`` / ``sf_fast_*``: the edge map alone (``detectEdges`` / ``FastEdgeDetector``,
  bit-identical outputs; goal at 320x240: <= 8 ms);
- ``sf_opencv_stage_*`` / ``sf_fast_stage_*``: map + ``computeOrientation`` + ``edgesNms``
  (r=2, s=0, m=1), the full NMS'd map (``EdgeDetector.strength``);
- ``sf_fast_detect_*``: what the pipeline's edge stage runs for a uint8 BGR crop
  (``EdgeDetector.detect`` without a polygon: RGB float conversion, map, NMS only where the map
  exceeds the threshold, threshold); bit-identical to thresholding the OpenCV stage.

Values are wall-clock medians (``bench.common.median_time``, after ``cv2.setNumThreads(1)`` and
pinning to one core); the notes add the median thread CPU time, which other processes sharing the
core do not inflate.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from bench.common import Figure, median_time, pin_one_core
from vision.edges import EdgeConfig, EdgeDetector
from vision.sf import fast, model, synthetic

SIZES = ((320, 240), (640, 480), (1280, 720))
TREES = (1, 2, 4)
MODELS_DIR = Path(__file__).resolve().parents[1] / "vision" / "models"


def _model() -> tuple[model.Model, Path | None, str]:
    found = sorted(MODELS_DIR.glob("sf*.yml*"), key=lambda p: p.stat().st_mtime)
    if found:
        return model.load_model(found[-1]), found[-1], found[-1].name
    rng = np.random.default_rng(0)
    return model.random_model(rng, n_trees=8, depth=13, bins_per_leaf=24), None, "random 8x depth-13"


def _frame() -> tuple[np.ndarray, str]:
    """``(uint8 RGB 1280x720 frame, what it is)``."""
    try:
        from dataclasses import replace

        from sitl.bridges.renderer import shared_renderer
        from sitl.datasets import edges as ED

        cfg = replace(ED.eval_config(frames_per_class=1), airports=ED.EVAL_AIRPORTS[:1], weather=(("clear", 1),),
                      full_frame_frac=1.0, full_frame_px=1280)
        frame = next(s.image for s in ED.generate(cfg, shared_renderer()) if s.kind == "full")
        return cv2.resize(frame, (1280, 720), interpolation=cv2.INTER_AREA), f"rendered frame, {cfg.airports[0]}"
    except Exception as exc:  # noqa: BLE001 - no GPU/EGL: fall back to a synthetic scene
        img, _ = synthetic.shapes_scene(np.random.default_rng(0), 720, 1280)
        return (img * 255).astype(np.uint8), f"synthetic shapes scene (renderer unavailable: {exc})"


def _cpu_median(fn, repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.thread_time()
        fn()
        samples.append(time.thread_time() - t0)
    return statistics.median(samples)


def _timed(fn, repeat: int) -> tuple[float, str]:
    """(wall median in ms, note with the CPU-time median)."""
    wall = median_time(fn, repeat=repeat)
    return wall * 1e3, f"cpu-time median {_cpu_median(fn, repeat) * 1e3:.2f} ms"


def run() -> list[Figure]:
    cv2.setNumThreads(1)
    pin_one_core()
    forest, path, name = _model()
    frame, source = _frame()
    figures: list[Figure] = []
    with tempfile.TemporaryDirectory() as tmp:
        if path is None:
            path = model.save_model(forest, Path(tmp) / "random.yml.gz")
        for w, h in SIZES:
            img = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
            bgr = np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0
            grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
            repeat = 41 if w <= 320 else (15 if w <= 640 else 7)
            size = f"{w}x{h}"
            goal = "<= 8 ms" if w == 320 else ""
            for nte in TREES:
                m = forest.with_trees_to_evaluate(nte)
                mpath = model.save_model(m, Path(tmp) / f"m{nte}.yml")
                model.validate_model(mpath)  # never hand OpenCV an unchecked file
                sed = cv2.ximgproc.createStructuredEdgeDetection(str(mpath))
                fd = fast.FastEdgeDetector(m, h, w)
                e = fd(rgb)  # compile / warm
                if not np.array_equal(e, sed.detectEdges(rgb)):
                    raise AssertionError(f"fast edge map differs from OpenCV's at {size}, {nte} trees")

                def cv_stage(sed=sed, rgb=rgb):
                    e = sed.detectEdges(rgb)
                    return sed.edgesNms(e, sed.computeOrientation(e), r=2, s=0, m=1.0)

                det = EdgeDetector(EdgeConfig(method="sf", model_path=str(path), sf_trees=nte, work_size_px=max(w, h)))
                t, note = _timed(lambda sed=sed, rgb=rgb: sed.detectEdges(rgb), repeat)
                figures.append(Figure(f"sf_opencv_{size}_trees{nte}", t, "ms", goal,
                                      f"cv2 detectEdges, model {name}, {source}; {note}"))
                t, note = _timed(lambda fd=fd, rgb=rgb: fd(rgb), repeat)
                figures.append(Figure(f"sf_fast_{size}_trees{nte}", t, "ms", goal,
                                      f"vision.sf.fast (numba={fast.HAVE_NUMBA}), output identical to "
                                      f"OpenCV's; {note}"))
                t, note = _timed(cv_stage, repeat)
                figures.append(Figure(f"sf_opencv_stage_{size}_trees{nte}", t, "ms", "",
                                      f"detectEdges + computeOrientation + edgesNms; {note}"))
                t, note = _timed(lambda fd=fd, rgb=rgb: fd.nms(fd(rgb)), repeat)
                figures.append(Figure(f"sf_fast_stage_{size}_trees{nte}", t, "ms", "",
                                      f"fast map + orientation + NMS, full map, identical to OpenCV's; {note}"))
                t, note = _timed(lambda det=det, bgr=bgr: det.detect(bgr), repeat)
                figures.append(Figure(f"sf_fast_detect_{size}_trees{nte}", t, "ms", "",
                                      f"EdgeDetector.detect (BGR crop -> binary map, NMS only at the "
                                      f"{(e > 0.1).mean():.0%} of pixels above sf_threshold 0.1); {note}"))
            getter = cv2.ximgproc.createRFFeatureGetter()
            padded = cv2.copyMakeBorder(rgb, 8, 8, 8, 8, cv2.BORDER_REFLECT)
            feats = np.zeros(((h + 16) // 2, (w + 16) // 2, 13), np.float32)
            t, note = _timed(lambda g=getter, p=padded, f=feats: g.getFeatures(p, f, 4, 0, 2, 13, 4), repeat)
            figures.append(Figure(f"sf_features_opencv_{size}", t, "ms", "",
                                  f"cv2 RFFeatureGetter (the feature step of detectEdges); {note}"))
            fd = fast.FastEdgeDetector(forest, h, w, n_trees_eval=1)
            t, note = _timed(lambda fd=fd, rgb=rgb: fd.channels(rgb), repeat)
            figures.append(Figure(f"sf_features_fast_{size}", t, "ms", "",
                                  f"vision.sf.fast channels, identical to RFFeatureGetter's; {note}"))
            t, note = _timed(lambda g=grey: cv2.Canny(g, 50, 150), repeat)
            figures.append(Figure(f"canny_{size}", t, "ms", "", f"grey uint8; {note}"))
    return figures
