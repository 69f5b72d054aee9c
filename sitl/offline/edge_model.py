"""Training and evaluating the Structured Forests edge model (``runway-sitl train-edges`` / ``eval-edges``).

``train-edges`` renders the edge training set (:mod:`sitl.datasets.edges`, training airports only),
trains a Structured Forest on it (:func:`vision.sf.train.train_and_save`), validates the file,
loads it in OpenCV and moves ``MODEL`` and ``<model>.train.json`` into place together.

``eval-edges`` renders the held-out set (``EVAL_AIRPORTS``, every weather class equally) and
compares the model with Canny on the same RoI crops, BSDS-style (:mod:`vision.sf.evaluate`,
tolerance 0.0075 of the crop diagonal): ODS and OIS per weather class and over all, PR curves
as PNG, and time per frame at 320x240, 640x480, 1280x720. Structured Forests maps are non-max
suppressed as the pipeline does (``edgesNms`` r=2, s=0, m=1) before the threshold sweep. Canny
is swept over its high threshold (low = 0.4 high) on the grey crop, raw and after the
pipeline's 5x5 sigma-1 Gaussian; each gets its best fixed threshold per class. Two operating
points of the pipeline's own Canny (one threshold each, no sweep) are scored too: ``canny_auto``
(thresholds from the crop's gradient percentile, ``EdgeConfig`` default) and ``canny_roi``
(from the runway region's gradients with a noise floor: ``canny_stats="roi"``, ``canny_noise_k``);
and ``sf_pipe``, the forest at the pipeline's threshold.

``--augment`` (``all`` or a comma list of :data:`sitl.datasets.augment.AUGMENTATIONS`) scores
every method again on the same crops degraded by each class (sensor noise, blur, JPEG, H.264,
greyscale, vignetting, low resolution, haze, glare, lens dirt, windscreen streaks), seeded per
crop and class; their rows are labelled ``+<class>`` (all weather classes pooled).

``sitl.cli.main.build_parser`` registers both with ``add_subcommands(sub)``; ``main`` here runs them
on their own (``python -m sitl.cli.edges``).
"""

from __future__ import annotations

import csv
import gc
import json
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from sitl.bridges.renderer import shared_renderer
from sitl.config.defaults import EDGES_FULL as FULL
from sitl.config.defaults import EDGES_QUICK as QUICK
from sitl.config.defaults import EDGES_RESULTS as DEFAULT_RESULTS
from sitl.config.defaults import MAX_MODEL_BYTES
from sitl.datasets import edges as ED
from sitl.errors import InputError
from sitl.output.atomic import atomic_write

SF_THRESHOLDS = np.linspace(0.02, 0.98, 25)
CANNY_HIGHS = np.array([4, 6, 8, 10, 13, 16, 20, 25, 32, 40, 50, 64, 80, 100, 128, 160, 200, 256, 320, 400], float)
TIMING_SIZES = ((320, 240), (640, 480), (1280, 720))

# Memory: each training process peaks near 2 x 4 x 2 x samples x 1807 B (features and one copy) plus the
# channel cache of every image (~1.3 MB each): 6.3 GB each at the full preset (measured), ~18 GB in all.


@dataclass(frozen=True)
class TrainEdgesOptions:
    """What ``train-edges`` takes (None: the preset's value)."""

    out: str = str(DEFAULT_RESULTS / "sf_runway.yml.gz")
    quick: bool = False
    scale: int | None = None
    trees: int | None = None
    samples: int | None = None
    min_child: int | None = None
    markings: str | None = None  # None: the class preset's
    classes: str = ED.DEFAULT_CLASSES  # a sitl.datasets.edges.CLASS_PRESETS name
    workers: int = 2
    seed: int = 0
    allow_large: bool = False
    quiet: bool = False
    augment: float = 0.0  # this share of the samples is added again, degraded by a random augmentation class


@dataclass(frozen=True)
class EvalEdgesOptions:
    """What ``eval-edges`` takes."""

    model: str | None = None  # None: the shipped model
    out: str = str(DEFAULT_RESULTS)
    frames_per_class: int = 8
    markings: str | None = None  # None: the class preset's
    classes: str = ED.DEFAULT_CLASSES  # a sitl.datasets.edges.CLASS_PRESETS name
    seed: int = 1000
    trees: int | None = None
    quick: bool = False
    no_timing: bool = False
    quiet: bool = False
    augment: str = "none"  # "none", "all" or a comma list of sitl.datasets.augment.AUGMENTATIONS


def _progress(label: str, quiet: bool):
    last = [0.0]

    def report(done: int, total: int) -> None:
        now = time.perf_counter()
        if not quiet and (now - last[0] > 10 or done == total):
            last[0] = now
            print(f"  {label}: {done}/{total} frames", flush=True)

    return report


def _positive(name: str, value: int, low: int = 1) -> int:
    if value < low:
        raise InputError(name, str(value), f"must be >= {low}")
    return value


def data_classes(classes: str, markings: str | None) -> tuple[bool, tuple[tuple[str, str], ...]]:
    """``--classes`` and ``--markings`` -> ``(merge_markings, relabel)`` for ``EdgeDataConfig``:
    the preset's, with ``--markings`` (when given) deciding runway paint alone."""
    preset = ED.class_preset(classes)
    if markings not in (None, "merge", "keep"):
        raise InputError("--markings", str(markings), "expected merge or keep")
    merge = preset.merge_markings if markings is None else markings == "merge"
    return merge, preset.relabel


def _class_flags(classes: str, markings: str | None) -> str:
    return f" --classes {classes}" + (f" --markings {markings}" if markings else "")


# train-edges -----------------------------------------------------------------------------------


def train_edges(args: TrainEdgesOptions) -> Path:
    """Render, train, validate, write ``MODEL`` and its ``.train.json``."""
    from vision.sf.model import load_model, validate_model
    from vision.sf.train import TrainConfig, train_and_save

    t0 = time.perf_counter()
    preset = dict(QUICK if args.quick else FULL)
    for key in ("scale", "trees", "samples", "min_child"):
        if getattr(args, key) is not None:
            preset[key] = _positive(f"--{key.replace('_', '-')}", getattr(args, key))
    workers = _positive("--workers", args.workers)
    out = Path(args.out)
    if not out.name.endswith((".yml.gz", ".yml")):
        raise InputError("--out", str(out), "must name a .yml.gz or .yml file")
    airports = ("EGFD",) if args.quick else ED.TRAIN_AIRPORTS
    weather = tuple((w, 1) for w in ED.EDGE_WEATHER) if args.quick else ED.TRAIN_WEATHER
    merge, relabel = data_classes(args.classes, args.markings)
    dcfg = ED.EdgeDataConfig(airports=airports, weather=weather, scale=preset["scale"], seed=args.seed,
                             runways_per_airport=1 if args.quick else 2, merge_markings=merge, relabel=relabel)
    if not ED.held_out(dcfg, ED.eval_config()):
        raise AssertionError("training and evaluation airports overlap")
    for icao in dcfg.airports:
        ED.runway_ends(icao)  # unknown airports fail here, before any rendering
    n_trees = preset["trees"]
    tcfg = TrainConfig(n_trees=n_trees, n_trees_eval=min(4, n_trees), n_pos=preset["samples"],
                       n_neg=preset["samples"], min_child=preset["min_child"], seed=args.seed,
                       n_workers=min(workers, n_trees))
    if not args.quiet:
        print(f"train-edges: rendering {dcfg.frames} frames at {len(dcfg.airports)} airports "
              f"({', '.join(dcfg.airports)})", flush=True)
    # an own renderer (None), closed before training: its scene cache holds GBs the trainer needs
    samples = ED.generate(dcfg, None, _progress("render", args.quiet))
    if not 0.0 <= args.augment <= 1.0:
        raise InputError("--augment", str(args.augment), "must be a fraction in [0, 1]")
    samples += augmented_copies(samples, args.augment, args.seed)
    gc.collect()
    t_render = time.perf_counter() - t0
    if not args.quiet:
        print(f"train-edges: {len(samples)} samples in {t_render:.0f} s; training {n_trees} trees "
              f"({preset['samples']} + {preset['samples']} patches each, {tcfg.n_workers} workers)", flush=True)
    staging = Path(tempfile.mkdtemp(prefix="train-edges-"))
    try:
        tmp_model = staging / out.name
        train_and_save([s.image for s in samples], [s.segmentation for s in samples], tcfg, tmp_model,
                       names=[s.name for s in samples])
        validate_model(tmp_model)
        _opencv_loads(tmp_model)
        meta_name = out.name.split(".")[0] + ".train.json"
        meta_path = staging / meta_name
        meta = json.loads(meta_path.read_text())
        total = time.perf_counter() - t0
        by_class: dict[str, int] = {}
        for s in samples:
            by_class[s.weather_class] = by_class.get(s.weather_class, 0) + 1
        meta.update({
            "command": "runway-sitl train-edges" + (" --quick" if args.quick else "")
            + "".join(f" --{k} {v}" for k in ("scale", "trees", "samples", "min_child")
                      if (v := getattr(args, k)) is not None).replace("min_child", "min-child")
            + (f" --augment {args.augment}" if args.augment else "") + _class_flags(args.classes, args.markings),
            "classes": args.classes,
            "edges_data": ED.config_dict(dcfg),
            "eval_airports": list(ED.EVAL_AIRPORTS),
            "samples_by_weather": by_class,
            "samples_by_kind": {k: sum(s.kind == k for s in samples) for k in ("roi", "full")},
            "samples": [s.manifest() for s in samples],
            "render_seconds": round(t_render, 1),
            "total_seconds": round(total, 1),
        })
        meta.pop("data", None)  # the per-sample manifest above carries the same hashes and more
        meta_path.write_text(_dumps_compact(meta))
        size = tmp_model.stat().st_size
        if size > MAX_MODEL_BYTES and not args.allow_large:
            raise InputError("--samples", str(preset["samples"]),
                             f"the model is {size / 1e6:.1f} MB, over {MAX_MODEL_BYTES / 1e6:.0f} MB; "
                             "use fewer samples, fewer trees or a larger --min-child")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(tmp_model), str(out))
        shutil.move(str(meta_path), str(out.with_name(meta_name)))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    model = load_model(out)
    if not args.quiet:
        print(f"train-edges: wrote {out} ({out.stat().st_size / 1e6:.2f} MB, {model.n_trees} trees x "
              f"{model.n_nodes} nodes) and {out.with_name(meta_name).name} in {time.perf_counter() - t0:.0f} s")
    return out


def _dumps_compact(doc: dict) -> str:
    """JSON with one line per list item of ``samples`` (thousands of them) and indented elsewhere."""
    rest = {k: v for k, v in doc.items() if k != "samples"}
    text = json.dumps(rest, indent=1)
    if "samples" not in doc:
        return text + "\n"
    items = ",\n  ".join(json.dumps(s, separators=(",", ":")) for s in doc["samples"])
    return text[:-2] + ',\n "samples": [\n  ' + items + "\n ]\n}\n"


def _opencv_loads(path: Path) -> None:
    """Load the file with OpenCV in a fresh process and run ``detectEdges`` once (a bad file can
    crash the loader, so not in this one)."""
    code = ("import sys, cv2, numpy as np; d = cv2.ximgproc.createStructuredEdgeDetection(sys.argv[1]); "
            "e = d.detectEdges(np.random.default_rng(0).random((64, 80, 3), dtype=np.float32)); "
            "assert e.shape == (64, 80) and np.isfinite(e).all()")
    res = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=300)
    if res.returncode != 0:
        raise InputError(str(path), "model", f"OpenCV could not load or run it: {res.stderr.strip()[-300:]}")


# eval-edges ------------------------------------------------------------------------------------


def _sf_maps(model_path: Path, images: list[np.ndarray], trees: int | None = None) -> list[np.ndarray]:
    """NMS'd edge maps. With ``trees``, that many trees are evaluated per location, by our fast path
    (the same bits OpenCV gives for a file that says so, without writing one)."""
    if trees is None:
        sed = cv2.ximgproc.createStructuredEdgeDetection(str(model_path))
        out = []
        for im in images:
            e = sed.detectEdges(im.astype(np.float32) / 255.0)
            out.append(sed.edgesNms(e, sed.computeOrientation(e), r=2, s=0, m=1.0))
        return out
    from vision.sf.fast import FastEdgeDetector
    from vision.sf.model import load_model

    fd = FastEdgeDetector(load_model(model_path), 64, 64, n_trees_eval=trees)  # buffers grow as needed
    return [fd.nms(fd(im.astype(np.float32) / 255.0), r=2, s=0, m=1.0).copy() for im in images]


def _counts(binarize, gts: list[np.ndarray], thresholds: np.ndarray) -> np.ndarray:
    from vision.sf.evaluate import default_tolerance, match_counts

    counts = np.zeros((len(gts), len(thresholds), 4), np.int64)
    for i, gt in enumerate(gts):
        tol = default_tolerance(gt.shape)
        for j, t in enumerate(thresholds):
            counts[i, j] = match_counts(binarize(i, float(t)), gt, tol)
    return counts


def evaluate_methods(model_path: Path, samples: list[ED.EdgeSample],
                     trees: int | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per-image, per-threshold counts ``(N, T, 4)`` and thresholds, for each method."""
    from skimage.morphology import thin

    from vision.edges import EdgeConfig, EdgeDetector
    from vision.sf.evaluate import boundaries

    gts = [boundaries(s.segmentation) for s in samples]
    maps = _sf_maps(model_path, [s.image for s in samples], trees)
    greys = [cv2.cvtColor(s.image, cv2.COLOR_RGB2GRAY) for s in samples]
    blurred = [cv2.GaussianBlur(g, (5, 5), 1.0) for g in greys]
    auto, roi = EdgeDetector(EdgeConfig()), EdgeDetector(EdgeConfig(canny_stats="roi", canny_noise_k=ROI_NOISE_K,
                                                                        canny_min_high=ROI_MIN_HIGH))
    regions = [runway_region(s.segmentation, roi.config.mask_margin_px) for s in samples]
    one = np.array([0.0])

    def operating(det: EdgeDetector, region: bool):  # noqa: ANN202 - a binarize callback
        def binarize(i: int, _t: float) -> np.ndarray:
            return det.canny(blurred[i], regions[i] if region else None) > 0
        return binarize

    sf_t = EdgeConfig().sf_threshold
    return {
        "canny_auto": (_counts(operating(auto, False), gts, one), one),
        "canny_roi": (_counts(operating(roi, True), gts, one), one),
        "sf_pipe": (_counts(lambda i, t: thin(maps[i] > sf_t), gts, one), one),
        "sf": (_counts(lambda i, t: thin(maps[i] >= t), gts, SF_THRESHOLDS), SF_THRESHOLDS),
        "canny": (_counts(lambda i, t: cv2.Canny(greys[i], 0.4 * t, t) > 0, gts, CANNY_HIGHS), CANNY_HIGHS),
        "canny_blur": (_counts(lambda i, t: cv2.Canny(blurred[i], 0.4 * t, t, L2gradient=True) > 0, gts,
                               CANNY_HIGHS), CANNY_HIGHS),
    }


# canny_roi in eval-edges: the runway region's statistics, a noise floor of 3 median gradients and a
# lower fixed floor than the default (which silences low-contrast crops); bench/bench_canny_stats.py
ROI_NOISE_K, ROI_MIN_HIGH = 3.0, 10.0


def runway_region(segmentation: np.ndarray, grow_px: int) -> np.ndarray:
    """uint8 mask of the runway's convex hull in a crop's segmentation, grown by ``grow_px`` (what
    the pipeline's RoI polygon covers); all ones when the crop shows no runway."""
    from scenes.types import SurfaceId

    ys, xs = np.nonzero(segmentation == SurfaceId.RUNWAY)
    mask = np.zeros(segmentation.shape, np.uint8)
    if len(xs) < 3:
        return mask + 255
    hull = cv2.convexHull(np.stack([xs, ys], axis=1).astype(np.int32))
    cv2.fillConvexPoly(mask, hull, 255)
    if grow_px > 0:
        k = 2 * grow_px + 1
        mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return mask


def augmented_copies(samples: list[ED.EdgeSample], fraction: float, seed: int) -> list[ED.EdgeSample]:
    """Degraded copies of a seeded ``fraction`` of ``samples``, each by one class drawn for it
    (domain randomisation for training: the clean sample stays too)."""
    from sitl.datasets.augment import AUGMENTATIONS, augment

    if fraction <= 0:
        return []
    names = list(AUGMENTATIONS)
    rng = np.random.default_rng([seed, 0xA06])
    out = []
    for i, s in enumerate(samples):
        if rng.random() < fraction:
            name = names[int(rng.integers(len(names)))]
            img = augment(s.image, name, np.random.default_rng([seed, 0xA06, i]))
            out.append(replace(s, name=f"{s.name}+{name}", image=img, weather_class=f"{s.weather_class}+{name}"))
    return out


def augmentation_classes(spec: str) -> list[str]:
    """``--augment`` -> class names (InputError naming the unknown ones)."""
    from sitl.datasets.augment import AUGMENTATIONS

    if spec in ("", "none"):
        return []
    names = list(AUGMENTATIONS) if spec == "all" else [n.strip() for n in spec.split(",") if n.strip()]
    bad = [n for n in names if n not in AUGMENTATIONS]
    if bad:
        raise InputError("--augment", ",".join(bad), f"unknown class; choose all or from {', '.join(AUGMENTATIONS)}")
    return names


def augmented_rows(model_path: Path, samples: list[ED.EdgeSample], classes: list[str], seed: int,
                   trees: int | None = None) -> list[dict]:
    """Every method on the samples degraded by each class (rows ``+<class>``, weather pooled)."""
    from sitl.datasets.augment import augment

    rows = []
    for k, name in enumerate(classes):
        aug = [replace(s, image=augment(s.image, name, np.random.default_rng([seed, k, i])))
               for i, s in enumerate(samples)]
        res = evaluate_methods(model_path, aug, trees)
        rows += [dict(r, weather=f"+{name}") for r in _table(aug, res)[0] if r["weather"] == "all"]
    return rows


def _table(samples: list[ED.EdgeSample], results: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[list[dict], dict]:
    from vision.sf.evaluate import summarize

    classes = [w for w in ED.EDGE_WEATHER if any(s.weather_class == w for s in samples)] + ["all"]
    rows, curves = [], {}
    for cls in classes:
        idx = np.array([i for i, s in enumerate(samples) if cls in ("all", s.weather_class)])
        for method, (counts, thr) in results.items():
            ev = summarize(counts[idx], thr)
            rows.append({"weather": cls, "method": method, "images": int(idx.size),
                         "ods_f": round(ev.ods_f, 4), "ods_precision": round(ev.ods_precision, 4),
                         "ods_recall": round(ev.ods_recall, 4), "ods_threshold": round(ev.ods_threshold, 4),
                         "ois_f": round(ev.ois_f, 4)})
            curves[(cls, method)] = ev
    return rows, curves


def _plot(curves: dict, path: Path, truth: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    classes = list(dict.fromkeys(c for c, _ in curves))
    cols = 4
    fig, axes = plt.subplots((len(classes) + cols - 1) // cols, cols, figsize=(4 * cols, 3.8 * 2), squeeze=False)
    style = {"sf": ("tab:red", "SF (ours)"), "canny": ("tab:blue", "Canny"),
             "canny_blur": ("tab:cyan", "Canny, blur 1")}
    for ax, cls in zip(axes.flat, classes, strict=False):
        for method, (color, label) in style.items():
            ev = curves.get((cls, method))
            if ev is None:
                continue
            keep = (ev.recall > 0) | (ev.precision < 1)
            ax.plot(ev.recall[keep], ev.precision[keep], color=color, label=f"{label} ODS {ev.ods_f:.3f}")
            ax.plot([ev.ods_recall], [ev.ods_precision], "o", color=color)
        f = np.linspace(0.1, 0.9, 9)
        r = np.linspace(0.01, 1, 100)
        for fv in f:  # iso-F curves
            with np.errstate(divide="ignore", invalid="ignore"):
                p = fv * r / (2 * r - fv)
            ok = (p > 0) & (p <= 1)
            ax.plot(r[ok], p[ok], color="0.85", lw=0.6, zorder=0)
        ax.set(title=cls, xlim=(0, 1), ylim=(0, 1), xlabel="recall", ylabel="precision")
        ax.legend(loc="lower left", fontsize=7)
    for ax in list(axes.flat)[len(classes):]:
        ax.axis("off")
    fig.suptitle(f"Runway RoI boundaries, held-out airports: Structured Forests vs Canny (ground truth: {truth})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _median_ms(fn, img, repeat: int) -> float:
    fn(img)  # warm-up
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(img)
        ts.append(time.perf_counter() - t)
    return 1000 * float(np.median(ts))


def time_methods(model_path: Path, frame: np.ndarray, repeat: int = 5) -> list[dict]:
    """ms per frame of SF (detectEdges, then orientation + NMS; 1, 2, 4 trees; OpenCV's and our fast
    path, which gives the same maps) and Canny, per size."""
    from vision.sf.fast import FastEdgeDetector
    from vision.sf.model import load_model, save_model

    model = load_model(model_path)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        detectors = {}
        for k in (1, 2, 4):
            if k <= model.n_trees:
                p = save_model(model.with_trees_to_evaluate(k), Path(tmp) / f"t{k}.yml.gz")
                detectors[k] = cv2.ximgproc.createStructuredEdgeDetection(str(p))
        for w, h in TIMING_SIZES:
            img = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
            rgb = img.astype(np.float32) / 255.0
            grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
            row = {"size": f"{w}x{h}", "threads": cv2.getNumThreads()}
            for k, sed in detectors.items():
                row[f"sf_{k}tree_ms"] = round(_median_ms(sed.detectEdges, rgb, repeat), 2)

                def full(x, sed=sed):
                    e = sed.detectEdges(x)
                    return sed.edgesNms(e, sed.computeOrientation(e), r=2, s=0, m=1.0)

                row[f"sf_{k}tree_nms_ms"] = round(_median_ms(full, rgb, repeat), 2)
            for k in detectors:
                fd = FastEdgeDetector(model, h, w, n_trees_eval=k)
                row[f"fast_{k}tree_ms"] = round(_median_ms(fd, rgb, repeat), 2)
                row[f"fast_{k}tree_nms_ms"] = round(_median_ms(lambda x, fd=fd: fd.nms(fd(x)), rgb, repeat), 2)
            row["canny_ms"] = round(_median_ms(lambda g: cv2.Canny(cv2.GaussianBlur(g, (5, 5), 1.0), 40, 100,
                                                                   L2gradient=True), grey, repeat), 2)
            rows.append(row)
    return rows


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def markdown_table(rows: list[dict], timing: list[dict]) -> str:
    """The ODS/OIS table (and timings) as Markdown."""
    by = {(r["weather"], r["method"]): r for r in rows}
    lines = ["| weather | crops | SF ODS | SF OIS | Canny ODS | Canny OIS | Canny+blur ODS | Canny+blur OIS "
             "| SF - best Canny (ODS) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for c in dict.fromkeys(r["weather"] for r in rows):
        sf, cn, cb = by[(c, "sf")], by[(c, "canny")], by[(c, "canny_blur")]
        d = sf["ods_f"] - max(cn["ods_f"], cb["ods_f"])
        lines.append(f"| {c} | {sf['images']} | {sf['ods_f']:.3f} | {sf['ois_f']:.3f} | {cn['ods_f']:.3f} | "
                     f"{cn['ois_f']:.3f} | {cb['ods_f']:.3f} | {cb['ois_f']:.3f} | {d:+.3f} |")
    lines += ["", "Pipeline operating points (one threshold each, F): SF at 0.1, Canny with the crop's automatic "
              "thresholds, Canny with the runway region's statistics and a noise floor:", "",
              "| weather | SF (0.1) | Canny auto | Canny RoI stats |", "|---|---:|---:|---:|"]
    for c in dict.fromkeys(r["weather"] for r in rows):
        lines.append(f"| {c} | {by[(c, 'sf_pipe')]['ods_f']:.3f} | {by[(c, 'canny_auto')]['ods_f']:.3f} | "
                     f"{by[(c, 'canny_roi')]['ods_f']:.3f} |")
    if timing:
        keys = [k for k in timing[0] if k not in ("size", "threads")]
        lines += ["", f"Time per frame, ms (median, {timing[0]['threads']} OpenCV threads; fast_*: vision.sf.fast, "
                  "one thread, the same maps):", "",
                  "| size | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
        lines += ["| " + r["size"] + " | " + " | ".join(f"{r[k]:.1f}" for k in keys) + " |" for r in timing]
    return "\n".join(lines) + "\n"


def _print_table(rows: list[dict]) -> None:
    by = {(r["weather"], r["method"]): r for r in rows}
    classes = list(dict.fromkeys(r["weather"] for r in rows))
    print(f"{'weather':<13}{'n':>5}  {'SF ODS':>7} {'SF OIS':>7}  {'Canny ODS':>9} {'OIS':>6}  "
          f"{'Canny+blur ODS':>14} {'OIS':>6}  {'SF - best Canny':>15}  {'SF@0.1':>6} {'C auto':>6} {'C roi':>6}")
    for c in classes:
        sf, cn, cb = by[(c, "sf")], by[(c, "canny")], by[(c, "canny_blur")]
        d = sf["ods_f"] - max(cn["ods_f"], cb["ods_f"])
        print(f"{c:<13}{sf['images']:>5}  {sf['ods_f']:>7.3f} {sf['ois_f']:>7.3f}  {cn['ods_f']:>9.3f} "
              f"{cn['ois_f']:>6.3f}  {cb['ods_f']:>14.3f} {cb['ois_f']:>6.3f}  {d:>+15.3f}  "
              f"{by[(c, 'sf_pipe')]['ods_f']:>6.3f} {by[(c, 'canny_auto')]['ods_f']:>6.3f} "
              f"{by[(c, 'canny_roi')]['ods_f']:>6.3f}")


def eval_data_config(args: EvalEdgesOptions) -> ED.EdgeDataConfig:
    """The held-out set ``args`` asks for (``--frames-per-class``, ``--seed``, ``--classes``, ``--quick``)."""
    per_class = _positive("--frames-per-class", args.frames_per_class)
    merge, relabel = data_classes(args.classes, args.markings)
    cfg = ED.eval_config(frames_per_class=per_class, seed=args.seed, merge_markings=merge, relabel=relabel)
    return replace(cfg, airports=cfg.airports[:1]) if args.quick else cfg


def evaluate_edges(args: EvalEdgesOptions, samples: list[ED.EdgeSample] | None = None) -> Path:
    """Held-out boundary P/R of the model vs Canny, per weather class, plus timings. ``samples``: the
    set ``eval_data_config(args)`` gives, when already rendered (rendering is the slow part and does
    not depend on the model; the same config gives the same bytes); None renders it."""
    from vision.sf.model import validate_model

    t0 = time.perf_counter()
    if args.model is None:
        from vision.edges import DEFAULT_SF_MODEL

        model_path = Path(DEFAULT_SF_MODEL)
    else:
        model_path = Path(args.model)
    if not model_path.is_file():
        raise InputError("--model", str(model_path), "no such file (run 'runway-sitl train-edges' first)")
    model_trees = validate_model(model_path).n_trees
    if args.trees is not None and not 1 <= args.trees <= model_trees:
        raise InputError("--trees", str(args.trees), f"expected 1..{model_trees} (the model's trees)")
    classes = augmentation_classes(args.augment)  # bad names fail before any rendering
    cfg = eval_data_config(args)
    if samples is None:
        samples = ED.generate(cfg, shared_renderer(), _progress("render", args.quiet))
    if not samples:
        raise InputError("eval-edges", "samples", "no usable held-out sample was rendered")
    results = evaluate_methods(model_path, samples, args.trees)
    rows, curves = _table(samples, results)
    rows += augmented_rows(model_path, samples, classes, args.seed, args.trees)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(out / "ods_ois.csv", rows)
    _plot(curves, out / "pr_curves.png", f"classes {args.classes}, "
          + ("runway paint merged into the runway" if cfg.merge_markings else "runway paint kept"))
    timing: list[dict] = []
    if not args.no_timing:
        frame = samples[0].image
        timing = time_methods(model_path, frame if args.quick else _timing_frame(cfg))
        _write_csv(out / "timing.csv", timing)
    doc = {
        "model": str(model_path), "model_bytes": model_path.stat().st_size,
        "trees_evaluated": args.trees or "the model file's numberOfTreesToEvaluate",
        "eval_airports": list(cfg.airports), "config": ED.config_dict(cfg),
        "tolerance": "0.0075 x crop diagonal (vision.sf.evaluate.default_tolerance)",
        "augment": classes, "canny_roi_noise_k": ROI_NOISE_K,
        "markings": "merge" if cfg.merge_markings else "keep",
        "classes": args.classes, "relabel": [list(p) for p in cfg.relabel],
        "rows": rows, "timing_ms": timing,
        "curves": {f"{c}/{m}": {k: ev.as_dict()[k] for k in ("thresholds", "precision", "recall", "f")}
                   for (c, m), ev in curves.items()},
        "samples": [s.manifest() for s in samples],
        "seconds": round(time.perf_counter() - t0, 1),
    }
    atomic_write(out / "eval.json", json.dumps(doc, indent=1) + "\n")
    atomic_write(out / "table.md", markdown_table(rows, timing))
    if not args.quiet:
        _print_table(rows)
        for r in timing:
            print("  ".join(f"{k} {v}" for k, v in r.items()))
        print(f"eval-edges: {len(samples)} held-out crops ({', '.join(cfg.airports)}); results in {out}/")
    return out


def _timing_frame(cfg: ED.EdgeDataConfig) -> np.ndarray:
    """One full held-out frame (clear weather) to time on."""
    one = replace(cfg, airports=cfg.airports[:1], weather=(("clear", 1),), full_frame_frac=1.0,
                  full_frame_px=max(cfg.width_px, cfg.height_px))
    return next(s.image for s in ED.generate(one, shared_renderer()) if s.kind == "full")
