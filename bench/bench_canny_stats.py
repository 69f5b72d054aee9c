"""Canny's automatic thresholds on clean and degraded runway crops: which statistics to set them from.

Held-out RoI crops of ``eval-edges`` (``--airports`` of ``EVAL_AIRPORTS``, every weather class,
``--frames`` per class), each degraded by a few :mod:`sitl.datasets.augment` classes; per variant
of :class:`vision.edges.EdgeConfig` the F-measure of the single operating point (no threshold sweep:
what the pipeline runs) against the id-buffer boundaries (BSDS matching, 0.0075 of the diagonal).
The runway region is the hull of the crop's runway pixels grown by the mask margin (the RoI).

    python -m bench.bench_canny_stats --frames 2 --airports 2
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import cv2
import numpy as np

from bench.common import Figure

CLASSES = ("clean", "noise", "jpeg", "h264", "grey", "haze", "streaks", "motion_blur", "low_res")


def variants() -> dict[str, object]:
    from vision.edges import EdgeConfig

    return {
        "crop p92 floor40 (default)": EdgeConfig(),
        "crop p92 floor10": EdgeConfig(canny_min_high=10),
        "crop p92 floor10 noise3": EdgeConfig(canny_noise_k=3, canny_min_high=10),
        "roi p92 floor10": EdgeConfig(canny_stats="roi", canny_min_high=10),
        "roi p92 floor10 noise3": EdgeConfig(canny_stats="roi", canny_noise_k=3, canny_min_high=10),
        "roi p92 floor10 noise4": EdgeConfig(canny_stats="roi", canny_noise_k=4, canny_min_high=10),
    }


def evaluate(frames: int, airports: int, seed: int = 1000) -> dict[str, dict[str, float]]:
    from sitl.bridges.renderer import shared_renderer
    from sitl.datasets import edges as ED
    from sitl.datasets.augment import augment
    from sitl.offline.edge_model import _counts, runway_region
    from vision.edges import EdgeDetector
    from vision.sf.evaluate import boundaries, summarize

    cfg = replace(ED.eval_config(frames_per_class=frames, seed=seed), airports=ED.EVAL_AIRPORTS[:airports])
    samples = ED.generate(cfg, shared_renderer())
    gts = [boundaries(s.segmentation) for s in samples]
    one = np.array([0.0])
    greys = {}
    for k, c in enumerate(CLASSES):
        imgs = [s.image if c == "clean" else augment(s.image, c, np.random.default_rng([seed, k, i]))
                for i, s in enumerate(samples)]
        greys[c] = [cv2.GaussianBlur(cv2.cvtColor(im, cv2.COLOR_RGB2GRAY), (5, 5), 1.0) for im in imgs]
    out: dict[str, dict[str, float]] = {}
    for name, ecfg in variants().items():
        det = EdgeDetector(ecfg)  # type: ignore[arg-type]
        regions = [runway_region(s.segmentation, ecfg.mask_margin_px) for s in samples]  # type: ignore[attr-defined]
        out[name] = {}
        for c in CLASSES:
            g = greys[c]

            def binarize(i: int, _t: float, g=g, det=det, regions=regions) -> np.ndarray:
                region = regions[i] if det.config.canny_stats == "roi" else None
                return det.canny(g[i], region) > 0

            out[name][c] = summarize(_counts(binarize, gts, one), one).ods_f
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_canny_stats", description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=2, help="frames per airport and weather class")
    ap.add_argument("--airports", type=int, default=2, help="held-out airports used (1-4)")
    args = ap.parse_args(argv)
    res = evaluate(args.frames, args.airports)
    print("| variant | " + " | ".join(CLASSES) + " |")
    print("|---|" + "---:|" * len(CLASSES))
    for name, row in res.items():
        print(f"| {name} | " + " | ".join(f"{row[c]:.3f}" for c in CLASSES) + " |")
    return 0


def run() -> list[Figure]:
    return [Figure(f"canny F {name} {c}", round(v, 4), "F") for name, row in evaluate(2, 2).items()
            for c, v in row.items()]


if __name__ == "__main__":
    sys.exit(main())
