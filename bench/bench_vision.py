"""The vision pipeline's frame budgets at 1280x720, on one core.

Run with ``.venv/bin/python -m bench vision``. Frames are the synthetic approach views of
``tests/vision/vision_synth.py`` (a textured runway with its markings, taxiway, apron and farmland
under a pinhole camera, 60 degree HFOV) until the renderer's frames are wired in.

* Tracking frame: CSRT update + Canny (or Structured Forests) edges on the RoI + Hough + merge +
  Kalman + geometry, i.e. ``VisionPipeline.process`` on a frame where no re-detection is due; per
  stage from ``Detection.timings_ms``. Goal <= 15 ms.
* Re-detection frame: features on the frame (at the bank's work scale 0.5, i.e. 640x360),
  ratio-test matching against 12 cached references, homography: ``RoiDetector.detect``. Goal
  <= 120 ms, for surf (ours), sift and orb with ``vision.references.DEFAULT_PARAMS``.

Clock: every figure is this thread's CPU time (``time.thread_time``) with the process pinned to one
core and OpenCV on one thread (run it as ``taskset -c 1 env LP_NUM_THREADS=1 .venv/bin/python -m
bench vision``), not the wall clock: on a machine shared with other jobs the wall clock also counts
the time spent waiting for the core. The per-stage split of the re-detection figures (in their notes)
is ``RoiDetector``'s own, wall-clock, timing.

The Structured Forests figures use the shipped model (``vision.edges.DEFAULT_SF_MODEL``, what a
scenario runs) and, for comparison with earlier figures, a random forest of 4 trees of depth 8:
the edge cost per pixel is the same for any forest of a size, but the lines stage depends on how
clean the edge map is, which only a trained model shows. One more shipped-model figure runs with
``EdgeConfig.sf_band_px = 8`` (off by default): the forest only near the predicted sidelines.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from bench.common import Figure, cpu_stage_clock, median_time, pin_one_core

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "vision"))
from vision_synth import Approach, reference_frames, render  # noqa: E402

from vision.edges import DEFAULT_SF_MODEL, EdgeConfig  # noqa: E402
from vision.pipeline import PipelineConfig, VisionPipeline  # noqa: E402
from vision.references import ReferenceBank  # noqa: E402
from vision.roi import RoiDetector  # noqa: E402
from vision.sf.model import random_model, save_model  # noqa: E402
from vision.tracker import TrackerConfig  # noqa: E402
from vision.types import Intrinsics, Status  # noqa: E402

W, H = 1280, 720
TRACK_GOAL, REDETECT_GOAL = "<= 15 ms", "<= 120 ms"
STAGES = ("track", "edges", "lines", "kalman", "geometry")


def _sequence(n: int = 10) -> list:
    return [render(Approach(distance_m=900 - 15 * k, lateral_m=10 - 0.3 * k, yaw_deg=1.0, glide_deg=5.0), W, H)
            for k in range(n)]


def _tracking(bank: ReferenceBank, shots: list, edges: EdgeConfig, label: str, rounds: int = 4) -> list[Figure]:
    cfg = PipelineConfig(tracker=TrackerConfig(redetect_every=10_000), edges=edges)
    pipe = VisionPipeline(cfg, bank, Intrinsics.from_fov(W, H, 60.0))
    with cpu_stage_clock():
        first = pipe.process(shots[0].image, shots[0].telemetry)
        if first.status is not Status.DETECTING:
            raise RuntimeError(f"bench: the runway was not detected in the first frame: {first.note}")
        order = list(range(1, len(shots))) + list(range(len(shots) - 2, -1, -1))  # ping-pong: motion stays smooth
        dets = [pipe.process(shots[i].image, shots[i].telemetry) for _ in range(rounds) for i in order]
    tracked = [d for d in dets if d.status is Status.TRACKING]
    if len(tracked) < len(dets) // 2:
        raise RuntimeError(f"bench: only {len(tracked)} of {len(dets)} frames were tracked")
    total = statistics.median(d.timings_ms["total"] for d in tracked)
    figs = [Figure(f"tracking frame {W}x{H}, {label}: total", total, "ms", TRACK_GOAL,
                   f"median of {len(tracked)} tracked frames, thread CPU time on one core; "
                   f"CSRT at scale {cfg.tracker.scale}")]
    for s in STAGES:
        figs.append(Figure(f"tracking frame {W}x{H}, {label}: {s}",
                           statistics.median(d.timings_ms.get(s, 0.0) for d in tracked), "ms"))
    return figs


def _redetection(shots: list) -> list[Figure]:
    refs = reference_frames(W, H, 12)
    figs = []
    for name in ("surf", "sift", "orb"):
        bank = ReferenceBank.build([f.image for f in refs], [f.polygon for f in refs], detector=name, work_scale=0.5)
        det = RoiDetector(bank)
        frames = [s.image for s in shots[:5]]
        it = iter(range(10**9))
        results = []

        def once(det: RoiDetector = det, frames: list = frames, it=it, results: list = results) -> None:
            results.append(det.detect(frames[next(it) % len(frames)]))

        t = median_time(once, repeat=10, warmup=1, clock=time.thread_time)
        found = [r for r in results if r.roi is not None]
        stages = {k: statistics.median(r.timings_ms[k] for r in results) for k in ("features", "match", "homography")}
        note = (f"thread CPU time on one core; 12 refs, work scale 0.5, {bank.detector_params}; "
                f"found {len(found)}/{len(results)}; "
                f"median {int(np.median([r.n_keypoints for r in results]))} frame keypoints, "
                f"{int(np.median([r.roi.inliers for r in found])) if found else 0} inliers; "
                + ", ".join(f"{k} {v:.1f} ms" for k, v in stages.items()) + " (wall clock)")
        figs.append(Figure(f"re-detection frame {W}x{H}, {name}", t * 1e3, "ms", REDETECT_GOAL, note))
    return figs


def run() -> list[Figure]:
    pin_one_core()
    cv2.setNumThreads(1)
    shots = _sequence()
    refs = reference_frames(W, H, 12)
    bank = ReferenceBank.build([f.image for f in refs], [f.polygon for f in refs], detector="surf", work_scale=0.5)
    figs = _tracking(bank, shots, EdgeConfig(method="canny"), "canny")
    figs += _tracking(bank, shots, EdgeConfig(method="sf", model_path=str(DEFAULT_SF_MODEL)),
                      "structured forests (shipped model)", rounds=2)
    figs += _tracking(bank, shots, EdgeConfig(method="sf", model_path=str(DEFAULT_SF_MODEL), sf_band_px=8.0),
                      "structured forests (shipped model, sf_band_px 8, off by default)", rounds=2)
    with tempfile.TemporaryDirectory() as tmp:
        model = save_model(random_model(np.random.default_rng(0), n_trees=4, depth=8), Path(tmp) / "sf.yml")
        random_edges = EdgeConfig(method="sf", model_path=str(model))
        figs += _tracking(bank, shots, random_edges, "structured forests (random 4x8)", rounds=2)
    figs += _redetection(shots)
    return figs
