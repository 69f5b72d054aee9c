"""The tracking frame of ``bench vision``, alone: per-stage medians, a cProfile, and the decisions.

``python -m bench.track_profile [--method canny|sf] [--rounds N] [--cpu] [--profile] [--band PX] [--trees N]
[--stride PX] [--csrt FIELD=VALUE ...] [--lines FIELD=VALUE ...] [--edges FIELD=VALUE ...] [--dump out.json]``

Builds the same pipeline and frames as :mod:`bench.bench_vision` (pinned to one core, one OpenCV
thread), runs the ping-pong sequence and prints the median per-stage timings of the tracked frames.
``--profile`` wraps the tracked frames in cProfile and prints the top functions by own and by
cumulative time. ``--cpu`` times the stages by the thread's CPU clock instead of the wall clock:
on a machine shared with other jobs the wall clock counts the time spent waiting for a core,
the CPU clock (nearly) only this process's work. ``--dump`` writes every frame's decisions
(status, measured, filtered and centre lines, offset, heading, the Hough lines and their
labels) as JSON, so two versions of the code can be compared for identical decisions (``--compare a.json b.json``).
Every run also prints its errors against the synthetic truth (:func:`errors`). ``--band``,
``--trees`` and ``--stride`` set ``EdgeConfig.sf_band_px``, ``sf_trees`` and ``sf_stride`` for ``--method sf``;
``--csrt`` a ``cv2.TrackerCSRT_Params`` field over ``TrackerConfig.csrt`` (YAML value); ``--lines`` a
``LinesConfig`` field (YAML value, e.g. ``subpixel=true``), ``--edges`` an ``EdgeConfig`` field (e.g.
``sf_snap_px=0``).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import json
import pstats
import statistics
import sys
from dataclasses import replace

import cv2
import yaml

from bench.bench_vision import STAGES, _sequence, reference_frames
from bench.common import cpu_stage_clock, pin_one_core
from vision.edges import DEFAULT_SF_MODEL, EdgeConfig
from vision.lines import LinesConfig
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.references import ReferenceBank
from vision.tracker import TrackerConfig
from vision.types import Intrinsics, Status

W, H = 1280, 720


def _line(ln: object) -> list[float] | None:
    return None if ln is None else [float(ln.r), float(ln.theta)]


def _record(d: object) -> dict:
    return {
        "status": d.status.name, "confidence": d.confidence,
        "measured": [_line(d.measured_left), _line(d.measured_right)],
        "filtered": [_line(d.left.line if d.left else None), _line(d.right.line if d.right else None)],
        "centre": _line(d.centreline.line if d.centreline else None),
        "offset": d.lateral_offset_m, "heading": d.heading_error_deg, "width": d.runway_width_m,
        "roi": None if d.roi is None else [float(x) for x in d.roi.polygon.ravel()],
        "hough": [[*_line(h.line), int(h.votes), int(h.side)] for h in d.hough],
    }


def _line_error_px(line: object, truth: object, rows: tuple[float, float]) -> float:
    """Largest horizontal distance (px) between ``line`` and the true sideline on two rows."""
    if line is None:
        return float("nan")
    return max(abs(line.u_at(v) - truth.u_at(v)) for v in rows)


def errors(shots: list, dets: list, order: list[int]) -> dict[str, float]:
    """Against the synthetic truth, over the tracked frames: the median and largest sideline error
    (px, the filtered lines on the true polygon's near and far rows) and lateral offset error (m),
    and the count of tracked frames."""
    idx = [0] + order * ((len(dets) - 1) // max(1, len(order)))
    lines, offs = [], []
    for k, d in zip(idx, dets, strict=True):
        if d.status is not Status.TRACKING:
            continue
        sh = shots[k]
        rows = (float(sh.polygon[0, 1]), float(sh.polygon[3, 1]))
        for fl, tl in ((d.left, sh.left), (d.right, sh.right)):
            lines.append(_line_error_px(fl.line if fl else None, tl, rows))
        if d.lateral_offset_m is not None:
            offs.append(abs(d.lateral_offset_m - sh.approach.lateral_m))
    return {"tracked": float(len(offs)), "line_med_px": statistics.median(lines), "line_max_px": max(lines),
            "offset_med_m": statistics.median(offs), "offset_max_m": max(offs)}


def run(method: str, rounds: int, profile: bool, cpu: bool = False, band_px: float = 0.0,
        trees: int | None = None, stride: int | None = None, upscale: float | None = None,
        csrt: dict[str, object] | None = None, lines: dict[str, object] | None = None,
        edge_fields: dict[str, object] | None = None,
        ) -> tuple[dict[str, float], list[dict], str, dict[str, float]]:
    with cpu_stage_clock() if cpu else contextlib.nullcontext():
        return _run(method, rounds, profile, band_px, trees, stride, upscale, csrt or {}, lines or {},
                    edge_fields or {})


def _run(method: str, rounds: int, profile: bool, band_px: float, trees: int | None, stride: int | None,
         upscale: float | None, csrt: dict[str, object], lines: dict[str, object],
         edge_fields: dict[str, object] | None = None,
         ) -> tuple[dict[str, float], list[dict], str, dict[str, float]]:
    pin_one_core()
    cv2.setNumThreads(1)
    shots = _sequence()
    refs = reference_frames(W, H, 12)
    bank = ReferenceBank.build([f.image for f in refs], [f.polygon for f in refs], detector="surf", work_scale=0.5)
    edges = (EdgeConfig(method="canny") if method == "canny"
             else EdgeConfig(method="sf", model_path=str(DEFAULT_SF_MODEL), sf_band_px=band_px,
                             sf_trees=trees or EdgeConfig.sf_trees, sf_stride=stride or EdgeConfig.sf_stride,
                             max_upscale=upscale or EdgeConfig.max_upscale))
    edges = replace(edges, **(edge_fields or {}))
    cfg = PipelineConfig(tracker=TrackerConfig(redetect_every=10_000, csrt={**TrackerConfig().csrt, **csrt}),
                         edges=edges, lines=replace(LinesConfig(), **lines))
    pipe = VisionPipeline(cfg, bank, Intrinsics.from_fov(W, H, 60.0))
    dets = [pipe.process(shots[0].image, shots[0].telemetry)]
    order = list(range(1, len(shots))) + list(range(len(shots) - 2, -1, -1))
    prof = cProfile.Profile() if profile else None
    for _ in range(rounds):
        for i in order:
            if prof:
                prof.enable()
            dets.append(pipe.process(shots[i].image, shots[i].telemetry))
            if prof:
                prof.disable()
    tracked = [d for d in dets if d.status is Status.TRACKING]
    med = {s: statistics.median(d.timings_ms.get(s, 0.0) for d in tracked) for s in ("total", *STAGES)}
    text = ""
    if prof:
        out = io.StringIO()
        st = pstats.Stats(prof, stream=out)
        st.sort_stats("tottime").print_stats(30)
        st.sort_stats("cumulative").print_stats(40)
        text = out.getvalue()
    return med, [_record(d) for d in dets], text, errors(shots, dets, order)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.track_profile")
    ap.add_argument("--method", choices=("canny", "sf"), default="canny")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--cpu", action="store_true", help="time by the thread's CPU clock")
    ap.add_argument("--band", type=float, default=0.0, help="EdgeConfig.sf_band_px (0: off, the default)")
    ap.add_argument("--trees", type=int, help="EdgeConfig.sf_trees (default: EdgeConfig's)")
    ap.add_argument("--stride", type=int, help="EdgeConfig.sf_stride (default: EdgeConfig's)")
    ap.add_argument("--upscale", type=float, help="EdgeConfig.max_upscale for --method sf (default: EdgeConfig's)")
    ap.add_argument("--csrt", action="append", default=[], metavar="FIELD=VALUE",
                    help="a cv2.TrackerCSRT_Params field over TrackerConfig's (repeatable)")
    ap.add_argument("--lines", action="append", default=[], metavar="FIELD=VALUE",
                    help="a vision.lines.LinesConfig field (repeatable)")
    ap.add_argument("--edges", action="append", default=[], metavar="FIELD=VALUE",
                    help="a vision.edges.EdgeConfig field (repeatable)")
    ap.add_argument("--dump")
    ap.add_argument("--compare", nargs=2)
    a = ap.parse_args(argv)
    if a.compare:
        x, y = (json.load(open(p)) for p in a.compare)
        diff = [k for k, (p, q) in enumerate(zip(x, y, strict=True)) if p != q]
        print(f"{len(x)} frames, {len(diff)} differ: {diff[:20]}")
        return 1 if diff else 0
    csrt, lines, edge_fields = ({k: yaml.safe_load(v) for k, _, v in (item.partition("=") for item in items)}
                                for items in (a.csrt, a.lines, a.edges))
    med, recs, text, err = run(a.method, a.rounds, a.profile, a.cpu, a.band, a.trees, a.stride, a.upscale, csrt,
                               lines, edge_fields)
    print(a.method, " ".join(f"{k} {v:.2f}" for k, v in med.items()))
    print("errors", " ".join(f"{k} {v:.3f}" for k, v in err.items()))
    if text:
        print(text)
    if a.dump:
        with open(a.dump, "w") as f:
            json.dump(recs, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
