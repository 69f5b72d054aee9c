"""``train-edges`` and ``eval-edges``: the Structured Forests edge model."""

from __future__ import annotations

import argparse

from sitl.config.defaults import EDGES_FULL as FULL
from sitl.config.defaults import EDGES_RESULTS as DEFAULT_RESULTS
from sitl.config.defaults import MAX_MODEL_BYTES
from sitl.datasets.edges import CLASS_PRESETS, DEFAULT_CLASSES
from sitl.errors import EXIT_OK

_CLASSES_HELP = "; ".join(f"{k}: {p.description}" for k, p in CLASS_PRESETS.items()) + f" (default {DEFAULT_CLASSES})"


def cmd_train_edges(args: argparse.Namespace) -> int:
    from sitl.cli.common import options_from
    from sitl.offline.edge_model import TrainEdgesOptions, train_edges

    train_edges(options_from(args, TrainEdgesOptions))
    return EXIT_OK


def cmd_eval_edges(args: argparse.Namespace) -> int:
    from sitl.cli.common import options_from
    from sitl.offline.edge_model import EvalEdgesOptions, evaluate_edges

    evaluate_edges(options_from(args, EvalEdgesOptions))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser(
        "train-edges", help="render runway scenes and train the Structured Forests edge model",
        description="Render approach frames at the training airports in every weather class, cut runway RoI "
        "crops (and some whole frames) with their id-buffer segmentations, train a Structured Forest and write "
        "MODEL plus <model>.train.json (config, seed, per-sample manifest, timings).",
    )
    t.add_argument("--out", default=str(DEFAULT_RESULTS / "sf_runway.yml.gz"), metavar="MODEL",
                   help="model file (.yml.gz; default runs/edges/sf_runway.yml.gz)")
    t.add_argument("--quick", action="store_true", help="a tiny run (seconds), for tests")
    t.add_argument("--scale", type=int, default=None, help=f"frames multiplier (default {FULL['scale']})")
    t.add_argument("--trees", type=int, default=None, help=f"number of trees (default {FULL['trees']})")
    t.add_argument("--samples", type=int, default=None, metavar="N",
                   help=f"positive (and negative) patches per tree (default {FULL['samples']})")
    t.add_argument("--min-child", type=int, default=None, dest="min_child",
                   help=f"smallest node a split may leave (default {FULL['min_child']})")
    t.add_argument("--classes", choices=list(CLASS_PRESETS), default=DEFAULT_CLASSES,
                   help="what counts as a boundary: " + _CLASSES_HELP)
    t.add_argument("--markings", choices=["merge", "keep"], default=None,
                   help="runway paint: part of the runway (merge) or a segment of its own (keep); "
                   "default: the --classes preset's")
    t.add_argument("--workers", type=int, default=2, help="training processes (default 2)")
    t.add_argument("--seed", type=int, default=0, help="root seed of data and training (default 0)")
    t.add_argument("--allow-large", action="store_true", dest="allow_large",
                   help=f"write models over {MAX_MODEL_BYTES / 1e6:.0f} MB")
    t.add_argument("--augment", type=float, default=0.0, metavar="FRACTION",
                   help="add this share of the samples again, each degraded by a random sensor/windscreen class "
                   "(sitl.datasets.augment; default 0)")
    t.add_argument("--quiet", action="store_true", help="print nothing on success")
    t.set_defaults(func=cmd_train_edges)

    e = sub.add_parser(
        "eval-edges", help="evaluate the edge model against Canny on held-out airports",
        description="BSDS-style boundary precision/recall (ODS, OIS) of the Structured Forests model vs Canny "
        "at its best fixed thresholds, per weather class, on runway RoI crops at the held-out airports; PR "
        "curves as PNG; time per frame at 320x240, 640x480 and 1280x720.",
    )
    e.add_argument("--model", default=None, metavar="MODEL", help="model file (default: the shipped one)")
    e.add_argument("--out", default=str(DEFAULT_RESULTS), metavar="DIR", help="results folder")
    e.add_argument("--frames-per-class", type=int, default=8, dest="frames_per_class",
                   help="frames per airport and weather class (default 8)")
    e.add_argument("--classes", choices=list(CLASS_PRESETS), default=DEFAULT_CLASSES,
                   help="ground truth, what counts as a boundary: " + _CLASSES_HELP)
    e.add_argument("--markings", choices=["merge", "keep"], default=None,
                   help="ground truth: runway paint merged into the runway or kept as boundaries; "
                   "default: the --classes preset's")
    e.add_argument("--seed", type=int, default=1000, help="seed of the held-out set (default 1000)")
    e.add_argument("--trees", type=int, default=None, metavar="N",
                   help="trees evaluated per location (default: the model file's; the pipeline uses 2)")
    e.add_argument("--quick", action="store_true", help="one airport, and time on a crop")
    e.add_argument("--no-timing", action="store_true", dest="no_timing", help="skip the timings")
    e.add_argument("--augment", default="none", metavar="CLASSES",
                   help="also score on the crops degraded by these classes: all, or a comma list of noise, "
                   "motion_blur, defocus, jpeg, h264, grey, vignetting, low_res, haze, glare, lens_dirt, streaks")
    e.add_argument("--quiet", action="store_true", help="print nothing on success")
    e.set_defaults(func=cmd_eval_edges)

