"""Sub-pixel sidelines (vision.subpixel): angle errors with and without the refit, and its cost.

Run with ``.venv/bin/python -m bench subpixel``. The RoI is the truth polygon (the paper's
protocol), so the figures measure the lines stage alone.

Accuracy, on small runways at 320x240 (15-20 px wide at the threshold, one frame per case):

* ``synth plain`` / ``synth stripes``: the seven approaches of tests/vision/test_subpixel.py on
  the synthetic scene of tests/vision/vision_synth.py, the runway edged by the grass alone or
  with its 0.9 m white side stripes;
* ``scene``: EGFD 17 (46 m), EGHF 05 (30 m) and a 23 m strip drawn by ``scenes.renderer`` (ICAO
  side stripes 0.9 m, 0.45 m under 30 m wide; 2x supersampled with sensor noise, and 4x MSAA),
  four poses each, the truth from ``scenes.truth.runway_truth``.

Per case: the larger of the two sidelines' |angle error| and the |angle error| of the runway's
axis (vanishing point to the midpoint of the near row), for the edge-pixel fit (the default) and
the refit; the figures are the mean and the maximum over the cases, and how many cases the refit
made worse by more than 0.05 deg.

Cost, on one core: ``find_sidelines`` with and without the refit on a 320x240 and a 1280x720
frame (the crop is resized to ``EdgeConfig.work_size_px`` either way, so the refit's rows are a
few hundred at most).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from bench.common import Figure, median_time, pin_one_core, unpin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "vision"))
from vision_synth import SMALL_RUNWAY_POSES, Approach, Look, render  # noqa: E402

from vision.edges import EdgeConfig, EdgeDetector, crop_roi  # noqa: E402
from vision.geometry import intersect, line_from_points, polygon_bbox  # noqa: E402
from vision.lines import LinesConfig, find_sidelines  # noqa: E402
from vision.types import Line, Roi  # noqa: E402

SMALL = SMALL_RUNWAY_POSES
EDGE_FIT = LinesConfig()
REFIT = LinesConfig(subpixel=True)
# scene poses: (width at the threshold px, glide deg, lateral m, yaw deg, roll deg)
SCENE_POSES = ((17, 3.0, 0.0, 0.0, 0.0), (15, 4.0, 5.0, 1.0, 2.0), (20, 5.0, -4.0, -1.5, -3.0),
               (18, 3.0, 8.0, 2.0, 0.0))

Case = tuple[str, np.ndarray, np.ndarray, Line, Line]  # name, image, polygon, left, right


def _axis_angle(a: Line, b: Line, v_near: float) -> float:
    vp = intersect(a, b)
    if vp is None:
        return float("nan")
    mid = np.array([(a.u_at(v_near) + b.u_at(v_near)) / 2, v_near])
    d = np.asarray(vp, dtype=np.float64) - mid
    return math.atan2(d[0], -d[1])


def errors_deg(case: Case, cfg: LinesConfig) -> tuple[float, float]:
    """(larger sideline |angle error|, axis |angle error|) in degrees; NaN when a line is missing."""
    _, image, poly, left, right = case
    h, w = image.shape[:2]
    roi = Roi(poly, polygon_bbox(poly, w, h))
    ecfg = EdgeConfig()
    crop = crop_roi(image, roi, ecfg)
    m = find_sidelines(EdgeDetector(ecfg).detect(crop.image, crop.polygon), crop, roi, cfg)
    if m.left is None or m.right is None:
        return float("nan"), float("nan")
    side = max(abs(m.left.theta - left.theta), abs(m.right.theta - right.theta))
    v_near = float(max(poly[0, 1], poly[1, 1]))
    axis = abs(_axis_angle(m.left, m.right, v_near) - _axis_angle(left, right, v_near))
    return math.degrees(side), math.degrees(axis)


def synth_cases(stripes: bool) -> Iterator[Case]:
    for a in SMALL:
        f = render(a, 320, 240, look=Look(side_stripes=stripes))
        yield f"{a.distance_m:.0f} m / {a.width_m:.0f} m", f.image, f.polygon, f.left, f.right


def scene_cases() -> Iterator[Case]:
    from scenes.geometry import approach_pose
    from scenes.renderer import Renderer
    from scenes.truth import runway_truth
    from scenes.types import Airport, CameraIntrinsics, CameraModel, RunwayGeometry

    runways = (RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0),
               RunwayGeometry("05", "23", 30.0, 1029.0, 0.0, heading_deg=48.0),
               RunwayGeometry("09", "27", 23.0, 900.0, 0.0, heading_deg=90.0))
    intr = CameraIntrinsics.from_fov(320, 240, 60.0)
    models = {"ss2": CameraModel(supersample=2, noise_sigma=1.5), "msaa4": CameraModel(msaa_samples=4)}
    with Renderer() as r:
        for rwy in runways:
            airport = Airport("XXXX", rwy, seed=1)
            for wpx, glide, lat, yaw, roll in SCENE_POSES:
                pose = approach_pose(rwy, rwy.width_m * intr.fx / wpx, glide, lateral_m=lat,
                                     yaw_offset_deg=yaw, roll_deg=roll)
                t = runway_truth(rwy, pose, intr)
                if t.left_sideline_px is None or t.right_sideline_px is None:
                    continue
                ls, rs = t.left_sideline_px, t.right_sideline_px
                poly = np.array([ls[0], rs[0], rs[1], ls[1]], dtype=np.float64)
                left, right = line_from_points(ls[0], ls[1]), line_from_points(rs[0], rs[1])
                for name, model in models.items():
                    image = r.draw(airport, pose, intr, model=model, seed=3).rgb
                    yield f"{rwy.width_m:.0f} m {wpx} px {name}", image, poly, left, right


def _accuracy(group: str, cases: Iterator[Case]) -> list[Figure]:
    rows = []
    for case in cases:
        e, s = errors_deg(case, EDGE_FIT), errors_deg(case, REFIT)
        if not all(math.isfinite(x) for x in e + s):
            print(f"  {group} {case[0]}: a sideline missing, left out")
            continue
        rows.append((e, s))
        print(f"  {group:14s} {case[0]:22s} sideline edge fit {e[0]:5.2f} refit {s[0]:5.2f}   "
              f"axis edge fit {e[1]:5.2f} refit {s[1]:5.2f}")
    arr = np.array(rows)  # (cases, 2 configs, 2 errors)
    out = []
    for j, what in enumerate(("sideline", "axis")):
        for i, cfg in enumerate(("edge fit", "refit")):
            out.append(Figure(f"{group} {what} |angle error|, {cfg}, mean", float(arr[:, i, j].mean()), "deg"))
            out.append(Figure(f"{group} {what} |angle error|, {cfg}, max", float(arr[:, i, j].max()), "deg"))
        worse = int(np.sum(arr[:, 1, j] > arr[:, 0, j] + 0.05))
        out.append(Figure(f"{group} {what}: cases the refit made worse", worse, f"of {len(arr)}"))
    return out


def _cpu_ms(fn: Callable[[], object], repeat: int = 60) -> float:
    """Median CPU time of ``fn()`` (ms): on a loaded machine the wall time counts other processes."""
    return median_time(fn, repeat=repeat, warmup=1, clock=time.process_time) * 1e3


def _cost() -> list[Figure]:
    out = []
    for w, h, a in ((320, 240, SMALL[0]), (1280, 720, Approach(distance_m=1000, width_m=45))):
        f = render(a, w, h)
        roi = Roi(f.polygon, polygon_bbox(f.polygon, w, h))
        ecfg = EdgeConfig()
        crop = crop_roi(f.image, roi, ecfg)
        edges = EdgeDetector(ecfg).detect(crop.image, crop.polygon)
        wall, cpu = {}, {}
        for name, cfg in (("off", EDGE_FIT), ("on", REFIT)):
            def lines(cfg: LinesConfig = cfg, edges: np.ndarray = edges, crop=crop, roi: Roi = roi) -> object:
                return find_sidelines(edges, crop, roi, cfg)
            wall[name] = median_time(lines, repeat=30) * 1e3
            cpu[name] = _cpu_ms(lines)
        note = (f"lines stage {cpu['off']:.2f} ms CPU without the refit, {cpu['on']:.2f} ms with it; "
                f"crop {crop.image.shape[1]}x{crop.image.shape[0]}")
        out.append(Figure(f"refit CPU time per frame at {w}x{h} (one core)", cpu["on"] - cpu["off"], "ms", note=note))
        out.append(Figure(f"refit wall time per frame at {w}x{h} (one core)", wall["on"] - wall["off"], "ms"))
    return out


def run() -> list[Figure]:
    pin_one_core()
    try:
        cost = _cost()
    finally:
        unpin()
    return (cost + _accuracy("synth plain", synth_cases(False)) + _accuracy("synth stripes", synth_cases(True))
            + _accuracy("scene", scene_cases()))
