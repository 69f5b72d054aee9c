"""The RoI stage in fog, rain and at night: frames with the runway found, and IoU with the truth.

A small set, not the paper sweep: ``--frames`` frames on the nominal glide path of a scenario
(default ``paper-base``: EGFD 17, 640x360) from ``--far`` to ``--near`` metres before the threshold,
rendered in each weather of ``--weathers``; the RoI is found in each by the bank's feature matching
(the pipeline's re-detection) and, with ``--lights``, by the light-pattern detector where matching
finds nothing. A frame counts as found when the RoI's polygon overlaps the true runway polygon
with IoU >= 0.5; the mean IoU is over those frames.

    python -m bench.bench_roi_conditions --variants "clear:none:clear" "clahe:clahe:clear" \\
        "clahe+banks:clahe:clear,fog,night"

Each variant is ``label:contrast:conditions``. Banks are rendered into a scratch folder (not the
user's cache). As ``python -m bench roi_conditions`` it runs the default set and writes figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from bench.common import Figure

WEATHERS: dict[str, dict[str, object]] = {
    "clear": {},
    "fog1200": {"weather.visibility_m": 1200},
    "night": {"weather.night": True},
    "rain": {"weather.rain": 0.7, "weather.overcast": 0.8},
}
DEFAULT_VARIANTS = ("base:none:clear", "clahe:clahe:clear", "clahe+banks:clahe:clear,fog,night,rain")


@dataclass
class Score:
    found: int = 0
    frames: int = 0
    iou_sum: float = 0.0
    lights_found: int = 0

    @property
    def mean_iou(self) -> float:
        return self.iou_sum / self.found if self.found else 0.0


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    from vision.geometry import polygon_area, polygon_intersection_area

    inter = polygon_intersection_area(a, b)
    union = polygon_area(a) + polygon_area(b) - inter
    return float(inter / union) if union > 0 else 0.0


def _frames(prep, count: int, near_m: float, far_m: float):  # noqa: ANN001, ANN202 - hall types
    """BGR frames and true polygons on the nominal glide path in the scenario's weather."""
    import math

    from sitl.bridges import references as refs
    from sitl.bridges.renderer import shared_renderer

    sc = prep.scenario
    views = []
    for d in np.geomspace(far_m, near_m, count):
        h = (float(d) + sc.approach.aim_point_m) * math.tan(math.radians(sc.approach.glideslope_deg))
        views.append(refs.ReferenceView(-float(d), 0.0, h, -sc.approach.glideslope_deg))
    images, polys = refs.render_references(prep.world, sc, views, shared_renderer(), sc.weather)
    return images, polys


def evaluate(scenario: str, weather: str, variants: list[str], frames: int, near_m: float, far_m: float,
             lights: bool, extra: list[str] | None = None) -> dict[str, Score]:
    """Score each variant (``label:contrast:conditions``) on ``frames`` frames in ``weather``."""
    from sitl.bridges.references import build_reference_bank
    from sitl.config.overrides import parse_set
    from sitl.world.setup import prepare
    from vision.roi import RoiConfig, RoiDetector

    sets = {**WEATHERS[weather], **parse_set(extra or [])}
    prep = prepare(scenario, sets)
    images, truths = _frames(prep, frames, near_m, far_m)
    out: dict[str, Score] = {}
    for spec in variants:
        label, contrast, conds = spec.split(":")
        bprep = prepare(scenario, {**sets, "vision.contrast": contrast,
                                   "vision.bank_conditions": conds.split(",")})
        with tempfile.TemporaryDirectory() as cache:
            bank = build_reference_bank(bprep, count=bprep.scenario.vision.references,
                                        detector=bprep.scenario.vision.detector, cache_dir=cache)
        det = RoiDetector(bank, RoiConfig(lights=lights))
        s = out[label] = Score()
        for img, truth in zip(images, truths, strict=True):
            s.frames += 1
            res = det.detect(img)
            poly = res.roi.polygon if res.roi is not None else None
            from_lights = res.roi is not None and res.roi.reference == -1
            iou = _iou(poly, truth) if poly is not None else 0.0
            if iou >= 0.5:
                s.found += 1
                s.iou_sum += iou
                s.lights_found += int(from_lights)
    return out


def _table(rows: list[tuple[str, str, Score]]) -> str:
    lines = ["| weather | variant | found | mean IoU | by lights |", "|---|---|---|---|---|"]
    for w, label, s in rows:
        lines.append(f"| {w} | {label} | {s.found}/{s.frames} | {s.mean_iou:.2f} | {s.lights_found} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_roi_conditions", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper-base")
    ap.add_argument("--weathers", nargs="+", default=list(WEATHERS), choices=list(WEATHERS))
    ap.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS))
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--near", type=float, default=300.0)
    ap.add_argument("--far", type=float, default=1400.0)
    ap.add_argument("--lights", action="store_true", help="fall back on the light-pattern detector")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", default=None, help="write the scores here")
    args = ap.parse_args(argv)
    rows = []
    t0 = time.perf_counter()
    for w in args.weathers:
        for label, s in evaluate(args.scenario, w, args.variants, args.frames, args.near, args.far, args.lights,
                                 args.set).items():
            rows.append((w, label, s))
    print(_table(rows))
    print(f"({time.perf_counter() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump([{"weather": w, "variant": label, "found": s.found, "frames": s.frames,
                        "mean_iou": round(s.mean_iou, 3), "lights_found": s.lights_found} for w, label, s in rows],
                      fh, indent=1)
    return 0


def run() -> list[Figure]:
    figs = []
    for w in WEATHERS:
        for label, s in evaluate("paper-base", w, list(DEFAULT_VARIANTS), 12, 300.0, 1400.0, True).items():
            figs.append(Figure(f"roi found {w} {label}", s.found / max(1, s.frames), "fraction",
                               note=f"{s.found}/{s.frames}, mean IoU {s.mean_iou:.2f}, {s.lights_found} by lights"))
    return figs


if __name__ == "__main__":
    sys.exit(main())
