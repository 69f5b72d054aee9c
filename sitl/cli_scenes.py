"""The ``render`` and ``dataset`` subcommands of ``runway-sitl``.

``sitl.cli.build_parser`` registers them with ``add_subcommands(sub)``. Each handler checks all
of its input first (scenario, runway, numbers, output paths) and raises ``InputError`` before
anything is written; the CLI prints it as one line and exits with 2. ``main`` here runs the two
subcommands on their own (``python -m sitl.cli_scenes``) with the same error handling.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from scenes.renderer import Renderer
from scenes.types import SurfaceId
from sitl import scenes_bridge as bridge
from sitl.errors import InputError

EXIT_OK, EXIT_INPUT = 0, 2
MAX_DISTANCE_M = 100_000.0
_renderer: Renderer | None = None


def shared_renderer() -> Renderer:
    """One EGL renderer per process, made on first use (commands run in-process reuse it)."""
    global _renderer
    if _renderer is None:
        _renderer = Renderer()
    return _renderer


def _overrides(values: list[str]) -> dict:
    from sitl.cli import _parse_set  # late: sitl.cli imports this module to build its parser

    return _parse_set(values)


def _png_path(text: str, option: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".png":
        raise InputError(option, text, "must name a .png file")
    if path.exists() and path.is_dir():
        raise InputError(option, text, "is a folder, not a file")
    return path


def _write_atomic(path: Path, payload: bytes) -> Path:
    """Write to a temporary file beside ``path``; return it, to be renamed once all are written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "wb") as fh:
        fh.write(payload)
    os.chmod(tmp, 0o644)  # mkstemp makes it private; an output file is for everyone to read
    return Path(tmp)


def _encode_png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise OSError("could not encode a PNG")
    return buf.tobytes()


# render ---------------------------------------------------------------------------------------


def cmd_render(args: argparse.Namespace) -> int:
    """One frame on the scenario's approach: PNG, ``<out>.truth.json``, optionally the id buffer."""
    from scenes.truth import runway_truth
    from sitl.frames import truth_dict
    from sitl.results import dumps_json
    from sitl.runner import prepare

    out = _png_path(args.out, "--out")
    ids_out = _png_path(args.ids, "--ids") if args.ids else None
    if not (math.isfinite(args.distance) and 0.0 < args.distance <= MAX_DISTANCE_M):
        raise InputError("--distance", str(args.distance), f"must be > 0 and at most {MAX_DISTANCE_M:.0f} m")
    if args.height is not None and not (math.isfinite(args.height) and 0.0 < args.height <= 10_000.0):
        raise InputError("--height", str(args.height), "must be > 0 and at most 10000 m")
    if args.glideslope is not None and not (math.isfinite(args.glideslope) and 0.0 < args.glideslope < 45.0):
        raise InputError("--glideslope", str(args.glideslope), "must be between 0 and 45 degrees")
    for name in ("cross", "pitch", "roll"):
        if getattr(args, name) is not None and not math.isfinite(getattr(args, name)):
            raise InputError(f"--{name}", str(getattr(args, name)), "must be a finite number")
    prep = prepare(args.scenario, _overrides(args.set))  # the scenario and its runway, as `run` checks them
    sc, world = prep.scenario, prep.world

    # On the approach: the glide path meets the runway at the aim point, as the autopilot flies it.
    gs = sc.approach.glideslope_deg if args.glideslope is None else args.glideslope
    height = args.height if args.height is not None else (args.distance + sc.approach.aim_point_m) * math.tan(
        math.radians(gs))
    path_deg = math.degrees(math.atan2(height, args.distance + sc.approach.aim_point_m))
    pitch = -path_deg if args.pitch is None else args.pitch
    state = bridge.state_at(world, -args.distance, args.cross, height, pitch_deg=pitch, roll_deg=args.roll,
                            speed_m_s=sc.approach.approach_speed_m_s)
    if args.look_at is not None:
        state = bridge.aim_state(world, state, sc.camera, world.runway_to_enu(np.array([args.look_at, 0.0, 0.0])))

    airport = bridge.airport_for(world, sc.seed, sc.weather.runway_surface, scene=sc.scene, source=prep.source)
    intr = bridge.intrinsics_for(sc.camera)
    model = bridge.camera_model_for(sc.camera, state)
    pose = bridge.pose_for(world, state, sc.camera)
    frame = shared_renderer().draw(airport, pose, intr, bridge.weather_for(sc.weather, sc.seed), model,
                                   ids=ids_out is not None, seed=sc.seed)
    truth = runway_truth(airport.runway, pose, intr, model)
    truth_path = out.with_suffix(".truth.json")
    doc = {
        "image": out.name,
        "ids_image": ids_out.name if ids_out else None,
        "ids": {s.name.lower(): int(s) for s in SurfaceId},  # the id image holds these raw values
        "scenario": sc.name,
        "airport": world.runway.airport,
        "runway": world.runway.designator,
        "width_px": intr.width,
        "height_px": intr.height,
        "camera": {
            "K": intr.K.tolist(),
            "dist_coeffs": intr.dist_coeffs.tolist(),
            "mount": sc.camera.mount,
            "position_enu_m": pose.position.tolist(),
            "rotation_world_from_camera": pose.R.tolist(),
        },
        "aircraft": {
            "along_track_m": -args.distance, "cross_track_m": args.cross, "height_m": height,
            "heading_deg": math.degrees(state.yaw_rad) % 360.0, "pitch_deg": math.degrees(state.pitch_rad),
            "roll_deg": math.degrees(state.roll_rad),
        },
        "truth": truth_dict(truth),
    }
    staged = [(_write_atomic(out, _encode_png(frame.rgb[..., ::-1])), out),
              (_write_atomic(truth_path, dumps_json(doc).encode("utf-8")), truth_path)]
    if ids_out is not None:
        staged.append((_write_atomic(ids_out, _encode_png(frame.ids)), ids_out))
    for tmp, final in staged:
        os.replace(tmp, final)
    if not args.quiet:
        print(f"{out} ({intr.width}x{intr.height}), truth in {truth_path}"
              f"{f', ids in {ids_out}' if ids_out else ''}; runway {truth.visible_fraction:.0%} in view")
    return EXIT_OK


# dataset --------------------------------------------------------------------------------------


def cmd_dataset(args: argparse.Namespace) -> int:
    """A LARD-style dataset of N images sampled in the approach cone."""
    from sitl.dataset import CONES, DatasetConfig, generate, validate
    from sitl.runner import prepare

    if args.cone not in CONES:
        raise InputError("--cone", args.cone, f"unknown cone; available: {', '.join(CONES)}")
    weather = tuple(w.strip() for w in args.weather.split(",") if w.strip())
    prep = prepare(args.scenario, _overrides(args.set))
    seed = prep.scenario.seed if args.seed is None else args.seed
    config = DatasetConfig(count=args.count, seed=seed, cone=CONES[args.cone](), weather=weather,
                           min_contrast=args.min_contrast, airframe=args.airframe, format=args.format)
    validate(config)
    result = generate(prep.world, prep.scenario, config, Path(args.out), shared_renderer(), overwrite=args.overwrite)
    if not args.quiet:
        print(f"{result.images} images and {result.csv_path.name} in {result.out_dir}/")
    return EXIT_OK


# registration ---------------------------------------------------------------------------------


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register ``render`` and ``dataset`` on the CLI's subparsers."""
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
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    r.add_argument("--quiet", action="store_true", help="print nothing on success")
    r.set_defaults(func=cmd_render)

    d = sub.add_parser(
        "dataset", help="generate a LARD-style labelled image dataset",
        description="Sample camera poses in an approach cone around the scenario's runway, render each and "
        "write DIR/images/*.png plus DIR/DIR.csv with LARD's columns (';'-separated).",
    )
    d.add_argument("scenario", help="scenario YAML file, or the name of a shipped one")
    d.add_argument("--format", default="lard", help="label format (lard)")
    d.add_argument("--count", type=int, required=True, metavar="N", help="number of images")
    d.add_argument("--out", required=True, metavar="DIR", help="output folder (must be new or empty)")
    d.add_argument("--seed", type=int, default=None, metavar="S", help="sampling seed (default: the scenario's)")
    d.add_argument("--cone", default="lard", help="approach cone: lard (2.2-3.8 deg) or glideslope (4-10 deg)")
    d.add_argument("--weather", default="scenario", metavar="A,B",
                   help="weather classes drawn from, e.g. clear,fog,rain,snow,dusk,night (default: the scenario's)")
    d.add_argument("--min-contrast", type=float, default=0.05, dest="min_contrast", metavar="C",
                   help="raise the visibility until the runway keeps this share of its contrast (0: off)")
    d.add_argument("--airframe", action="store_true", help="draw the nose of a nose-mounted camera")
    d.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    d.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    d.add_argument("--quiet", action="store_true", help="print nothing on success")
    d.set_defaults(func=cmd_dataset)


def main(argv: list[str] | None = None) -> int:
    """These subcommands on their own, with the CLI's error handling."""
    from sitl.cli_common import run_main

    return run_main(add_subcommands, argv)


if __name__ == "__main__":
    raise SystemExit(main())
