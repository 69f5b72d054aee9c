"""Defaults and choices that the CLI (which must start quickly) and the modules doing the work
(which import OpenCV, the renderer, numba) both need: one copy, in a module that imports nothing."""

from __future__ import annotations

from pathlib import Path

# Reference banks rendered along the approach (sitl.bridges.references).
BANK_NEAR_M, BANK_FAR_M = 400.0, 2500.0
DETECTORS = ("surf", "sift", "orb")
EDGE_DETECTORS = ("canny", "sf")

# LARD-style datasets (sitl.datasets.lard).
CONE_NAMES = ("lard", "glideslope")
DATASET_FORMATS = ("lard",)

# The Structured Forests edge model (sitl.offline.edge_model): where it is written, the full
# training run (sized to finish well within 60 min on 2 cores; measured figures in
# docs/results/edges/README.md) and the tiny one for tests, and the largest model file written.
EDGES_RESULTS = Path("runs") / "edges"  # under the working directory, as every output
EDGES_FULL = {"scale": 6, "trees": 8, "samples": 80_000, "min_child": 10}
EDGES_QUICK = {"scale": 1, "trees": 2, "samples": 1_500, "min_child": 8}
MAX_MODEL_BYTES = 8_000_000
