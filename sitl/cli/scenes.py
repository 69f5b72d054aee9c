"""``render`` and ``dataset``."""

from __future__ import annotations

import argparse
from pathlib import Path

from sitl.cli.common import add_gl_device, add_quiet, add_set, options_from
from sitl.config.defaults import CONE_NAMES, DATASET_FORMATS
from sitl.errors import EXIT_OK, InputError


def cmd_render(args: argparse.Namespace) -> int:
    from sitl.bridges.stills import StillOptions, check_still_options, render_still
    from sitl.config.overrides import parse_set
    from sitl.world.setup import prepare

    opts = options_from(args, StillOptions)
    check_still_options(opts)  # bad numbers fail before the scenario is read
    prep = prepare(args.scenario, parse_set(args.set))
    out, truth_path, ids_out, visible = render_still(prep, opts)
    if not args.quiet:
        print(f"{out} ({prep.scenario.camera.width_px}x{prep.scenario.camera.height_px}), truth in {truth_path}"
              f"{f', ids in {ids_out}' if ids_out else ''}; runway {visible:.0%} in view")
    return EXIT_OK


def cmd_dataset(args: argparse.Namespace) -> int:
    from sitl.bridges.renderer import shared_renderer
    from sitl.config.overrides import parse_set
    from sitl.datasets.lard import CONES as CONE_TYPES
    from sitl.datasets.lard import DatasetConfig, generate, validate
    from sitl.world.setup import prepare

    weather = tuple(w.strip() for w in args.weather.split(",") if w.strip())
    prep = prepare(args.scenario, parse_set(args.set))
    seed = prep.scenario.seed if args.seed is None else args.seed
    config = DatasetConfig(count=args.count, seed=seed, cone=CONE_TYPES[args.cone](), weather=weather,
                           min_contrast=args.min_contrast, airframe=args.airframe, format=args.format)
    validate(config)
    if args.count < 1:
        raise InputError("--count", str(args.count), "must be >= 1")
    result = generate(prep.world, prep.scenario, config, Path(args.out), shared_renderer(), overwrite=args.overwrite,
                      source=prep.source)
    if not args.quiet:
        print(f"{result.images} images and {result.csv_path.name} in {result.out_dir}/")
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser(
        "render", help="render one frame on the scenario's approach, with its ground truth",
        description="Render the scenario's camera at --distance before the threshold on the approach "
        "(height from --height, else --glideslope, else the scenario's glide path through its aim point). "
        "Writes the PNG, <out>.truth.json (corners A-D, sidelines, distances, intrinsics, pose) and, with "
        "--ids, the surface-id buffer as a PNG of raw ids.",
    )
    r.add_argument("scenario", help="scenario YAML file, or the name of a shipped one")
    r.add_argument("--distance", type=float, required=True, metavar="M", help="along-track metres before the threshold")
    alt = r.add_mutually_exclusive_group()
    alt.add_argument("--height", type=float, metavar="M", help="height above the threshold (m)")
    alt.add_argument("--glideslope", type=float, metavar="DEG", help="glide path angle (default: the scenario's)")
    r.add_argument("--cross", type=float, default=0.0, metavar="M", help="cross-track offset, + right (m)")
    r.add_argument("--pitch", type=float, default=None, metavar="DEG",
                   help="aircraft pitch (default: along the glide path)")
    r.add_argument("--roll", type=float, default=0.0, metavar="DEG", help="aircraft roll, + right wing down")
    r.add_argument("--look-at", type=float, default=None, metavar="M", dest="look_at",
                   help="turn the aircraft so the camera looks at this point of the centreline (m past the threshold)")
    r.add_argument("--out", required=True, metavar="FILE.png", help="the image to write")
    r.add_argument("--ids", metavar="FILE.png", help="also write the surface-id buffer (raw ids, see the JSON)")
    add_set(r)
    add_quiet(r)
    add_gl_device(r)
    r.set_defaults(func=cmd_render)

    d = sub.add_parser(
        "dataset", help="generate a LARD-style labelled image dataset",
        description="Sample camera poses in an approach cone around the scenario's runway, render each and "
        "write DIR/images/*.png plus DIR/DIR.csv with LARD's columns (';'-separated).",
    )
    d.add_argument("scenario", help="scenario YAML file, or the name of a shipped one")
    d.add_argument("--format", default="lard", choices=DATASET_FORMATS, help="label format (lard)")
    d.add_argument("--count", type=int, required=True, metavar="N", help="number of images")
    d.add_argument("--out", required=True, metavar="DIR", help="output folder (must be new or empty)")
    d.add_argument("--seed", type=int, default=None, metavar="S", help="sampling seed (default: the scenario's)")
    d.add_argument("--cone", default="lard", choices=CONE_NAMES,
                   help="approach cone: lard (2.2-3.8 deg) or glideslope (4-10 deg)")
    d.add_argument("--weather", default="scenario", metavar="A,B",
                   help="weather classes drawn from, e.g. clear,fog,rain,snow,dusk,night (default: the scenario's)")
    d.add_argument("--min-contrast", type=float, default=0.05, dest="min_contrast", metavar="C",
                   help="raise the visibility until the runway keeps this share of its contrast (0: off)")
    d.add_argument("--airframe", action="store_true", help="draw the nose of a nose-mounted camera")
    d.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    add_set(d)
    add_quiet(d)
    add_gl_device(d)
    d.set_defaults(func=cmd_dataset)
