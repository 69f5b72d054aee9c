"""Reference banks for the vision pipeline: rendered along a scenario's approach, or picked by an
operator from a real video.

- ``runway-sitl references build SCENARIO --count 12 --out DIR`` renders ``count`` frames of the
  scenario's runway from the approach (distances spread geometrically between ``--near`` and
  ``--far``, small lateral and vertical jitter from the scenario seed), marks the runway polygon
  from the same camera model the renderer uses (near-left, near-right, far-right, far-left:
  threshold to opposite threshold, as ``scenes.truth`` gives its corners), and saves the bank.
- ``runway-sitl references add VIDEO --frame N --roi x1,y1,...,x4,y4 --bank DIR`` adds one frame
  of a real video with an operator-drawn polygon to a bank (created if it does not exist).
- :func:`build_reference_bank` does the rendering for lockstep runs, cached on disk under a hash
  of everything the images depend on, so a bank is built once per airport, runway and camera.

References are rendered in clear daylight whatever the scenario's weather (they stand for the
survey images taken before the flight), with the scenario's seed, so the procedural
surroundings match what the camera sees in the run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from scenes.geometry import project_points
from scenes.renderer import Renderer
from scenes.truth import runway_corners_enu
from sitl import scenes_bridge as bridge
from sitl.errors import InputError
from sitl.scenario import Scenario, Weather
from sitl.world import World
from vision.references import BankError, ReferenceBank, check_polygon

__all__ = ["ReferenceView", "add_subcommands", "bank_cache_key", "build_reference_bank", "reference_views",
           "render_references"]

CACHE_VERSION = 1  # bump when the rendering of references changes
DEFAULT_NEAR_M, DEFAULT_FAR_M = 400.0, 2500.0
DETECTORS = ("surf", "sift", "orb")


@dataclass(frozen=True)
class ReferenceView:
    """Where one reference is taken: runway frame (m), pitch along the path (deg)."""

    along_m: float  # negative: before the threshold
    cross_m: float
    height_m: float
    pitch_deg: float


def reference_views(scenario: Scenario, count: int, near_m: float = DEFAULT_NEAR_M,
                    far_m: float = DEFAULT_FAR_M) -> list[ReferenceView]:
    """``count`` approach positions from ``far_m`` to ``near_m`` before the threshold (geometric
    spacing: the runway's size in the image goes as 1/distance), on the scenario's glide path
    through its aim point, with lateral jitter (+-1.5 % of the distance, at most 25 m) and
    glide-angle jitter (+-0.4 deg) drawn from the scenario seed."""
    _check_count_range(count, near_m, far_m)
    rng = np.random.default_rng([int(scenario.seed), 0x5EF])
    a = scenario.approach
    distances = np.geomspace(far_m, near_m, count) if count > 1 else np.array([math.sqrt(near_m * far_m)])
    views = []
    for d in distances:
        cross = float(rng.uniform(-1.0, 1.0)) * min(25.0, 0.015 * float(d))
        glide = a.glideslope_deg + float(rng.uniform(-0.4, 0.4))
        height = (float(d) + a.aim_point_m) * math.tan(math.radians(glide))
        views.append(ReferenceView(-float(d), cross, height, -glide))
    return views


def _check_count_range(count: int, near_m: float, far_m: float) -> None:
    if not 1 <= int(count) <= 100:
        raise InputError("--count", str(count), "must be between 1 and 100 (10-15 recommended)")
    if not (math.isfinite(near_m) and math.isfinite(far_m) and 50.0 <= near_m < far_m <= 20_000.0):
        raise InputError("--near/--far", f"{near_m}/{far_m}", "need 50 <= near < far <= 20000 m")


def _polygon_px(world: World, scenario: Scenario, state) -> np.ndarray:
    """(4, 2) runway polygon in the image (near-left, near-right, far-right, far-left)."""
    rwy = bridge.landing_runway(world, scenario.weather.runway_surface)
    pose = bridge.pose_for(world, state, scenario.camera)
    uv, z = project_points(runway_corners_enu(rwy, "thresholds"), pose, bridge.intrinsics_for(scenario.camera))
    if not np.all(z > 0):
        raise ValueError("runway corner behind the camera")
    return np.asarray(uv, dtype=np.float64)


def render_references(world: World, scenario: Scenario, views: list[ReferenceView],
                      renderer: Renderer) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """BGR images and polygons of the views (clear daylight, the scenario's seed and camera)."""
    airport = bridge.airport_for(world, scenario.seed, scenario.weather.runway_surface)
    intr = bridge.intrinsics_for(scenario.camera)
    weather = bridge.weather_for(Weather(), scenario.seed)
    images, polygons = [], []
    for i, v in enumerate(views):
        state = bridge.state_at(world, v.along_m, v.cross_m, v.height_m, pitch_deg=v.pitch_deg,
                                speed_m_s=scenario.approach.approach_speed_m_s)
        model = bridge.camera_model_for(scenario.camera, state)
        frame = renderer.draw(airport, bridge.pose_for(world, state, scenario.camera), intr, weather, model,
                              seed=int(scenario.seed) + i)
        images.append(np.ascontiguousarray(frame.rgb[..., ::-1]))
        polygons.append(_polygon_px(world, scenario, state))
    return images, polygons


def bank_cache_key(world: World, scenario: Scenario, count: int, detector: str, near_m: float = DEFAULT_NEAR_M,
                   far_m: float = DEFAULT_FAR_M) -> str:
    """Hash of everything the rendered bank depends on: runway, camera, seed, glide path, detector."""
    rw = world.runway
    doc = {
        "v": CACHE_VERSION,
        "runway": [rw.airport, rw.designator, rw.threshold_lat_deg, rw.threshold_lon_deg, rw.elevation_m,
                   rw.heading_deg, rw.length_m, rw.width_m, rw.displaced_threshold_m, rw.surface, rw.source],
        "surface": scenario.weather.runway_surface,
        "camera": scenario.camera.model_dump(mode="json"),
        "approach": [scenario.approach.glideslope_deg, scenario.approach.aim_point_m],
        "seed": int(scenario.seed),
        "count": int(count), "detector": detector, "range": [float(near_m), float(far_m)],
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def build_reference_bank(
    prep_or_world: object,
    scenario: Scenario | None = None,
    count: int = 12,
    detector: str = "surf",
    cache_dir: str | Path | None = None,
    renderer: Renderer | None = None,
    near_m: float = DEFAULT_NEAR_M,
    far_m: float = DEFAULT_FAR_M,
) -> ReferenceBank:
    """The scenario's rendered reference bank; with ``cache_dir``, loaded from
    ``cache_dir/<key>/`` when already built there (see :func:`bank_cache_key`), else built and saved.

    ``prep_or_world`` is a ``sitl.runner.Prepared`` (its scenario is used when ``scenario`` is None)
    or a ``World`` with ``scenario`` given.
    """
    world = getattr(prep_or_world, "world", prep_or_world)
    scenario = scenario if scenario is not None else getattr(prep_or_world, "scenario", None)
    if not isinstance(world, World) or scenario is None:
        raise TypeError("build_reference_bank needs a Prepared, or a World and its Scenario")
    if detector not in DETECTORS:
        raise InputError("--detector", detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    key = bank_cache_key(world, scenario, count, detector, near_m, far_m)
    target = Path(cache_dir) / key if cache_dir is not None else None
    if target is not None and (target / "manifest.json").exists():
        try:
            return ReferenceBank.load(target, detector=detector)
        except BankError:
            shutil.rmtree(target, ignore_errors=True)  # a broken cache is rebuilt, not trusted
    views = reference_views(scenario, count, near_m, far_m)
    images, polygons = render_references(world, scenario, views, renderer or _shared_renderer())
    rw = world.runway
    meta = {"airport": rw.airport, "runway": rw.designator, "source": "rendered", "scenario": scenario.name,
            "width_px": scenario.camera.width_px, "height_px": scenario.camera.height_px,
            "hfov_deg": scenario.camera.hfov_deg, "cache_key": key,
            "views": [[v.along_m, v.cross_m, v.height_m] for v in views]}
    names = [f"ref{i:02d}_{-v.along_m:.0f}m" for i, v in enumerate(views)]
    bank = ReferenceBank.build(images, polygons, detector=detector, names=names, meta=meta,
                               work_scale=work_scale_for(scenario.camera.width_px))
    if target is not None:
        _save_atomic(bank, target, dict(zip(names, images, strict=True)))
    return bank


def work_scale_for(width_px: int) -> float:
    """Feature detection scale for a frame width: frames are detected at about 640 px wide (the
    re-detection budget at 1280x720 is met at 0.5; smaller frames keep every pixel)."""
    return min(1.0, 640.0 / float(width_px))


def _save_atomic(bank: ReferenceBank, target: Path, images: dict[str, np.ndarray], keep_images: bool = False) -> None:
    """Save the bank and ``images`` (name -> BGR, under ``images/``; with ``keep_images`` those already
    in ``target/images`` too) in a sibling folder, then move it into place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}."))
    try:
        bank.save(staging)
        if keep_images and (target / "images").is_dir():
            shutil.copytree(target / "images", staging / "images")
        (staging / "images").mkdir(exist_ok=True)
        for name, img in images.items():
            if not cv2.imwrite(str(staging / "images" / f"{name}.png"), img):
                raise OSError(f"could not write {staging / 'images' / name}.png")
        os.chmod(staging, 0o755)
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
            shutil.rmtree(old, ignore_errors=True)
        os.replace(staging, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _shared_renderer() -> Renderer:
    from sitl.cli_scenes import shared_renderer

    return shared_renderer()


# Commands -------------------------------------------------------------------------------------


def parse_floats(text: str, n: int, option: str) -> list[float]:
    """``n`` comma-separated finite numbers, or InputError naming the option."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InputError(option, text, f"expected {n} comma-separated numbers")
    return values


def cmd_build(args: argparse.Namespace) -> int:
    from sitl.cli import _parse_set
    from sitl.runner import prepare

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "manifest.json").exists() and not args.overwrite:
        raise InputError("--out", args.out, "is a non-empty folder that is not a reference bank (use --overwrite)")
    if args.detector not in DETECTORS:
        raise InputError("--detector", args.detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    _check_count_range(args.count, args.near, args.far)
    prep = prepare(args.scenario, _parse_set(args.set))
    views = reference_views(prep.scenario, args.count, args.near, args.far)
    for v in views:  # every view must see the whole runway in front of the camera
        state = bridge.state_at(prep.world, v.along_m, v.cross_m, v.height_m, pitch_deg=v.pitch_deg)
        try:
            check_polygon(_polygon_px(prep.world, prep.scenario, state),
                          (prep.scenario.camera.height_px, prep.scenario.camera.width_px))
        except (ValueError, BankError) as exc:
            raise InputError(args.scenario, "camera", f"the runway is not in view {-v.along_m:.0f} m out: {exc}") \
                from None
    images, polygons = render_references(prep.world, prep.scenario, views, _shared_renderer())
    try:
        bank = ReferenceBank.build(images, polygons, detector=args.detector,
                                   work_scale=work_scale_for(prep.scenario.camera.width_px),
                                   names=[f"ref{i:02d}_{-v.along_m:.0f}m" for i, v in enumerate(views)],
                                   meta={"airport": prep.world.runway.airport, "runway": prep.world.runway.designator,
                                         "source": "rendered", "scenario": prep.scenario.name,
                                         "width_px": prep.scenario.camera.width_px,
                                         "height_px": prep.scenario.camera.height_px,
                                         "hfov_deg": prep.scenario.camera.hfov_deg})
    except BankError as exc:
        raise InputError(args.scenario, "references", str(exc)) from None
    _save_atomic(bank, out, {r.name: img for r, img in zip(bank.references, images, strict=True)})
    if not args.quiet:
        n_kp = [len(r.keypoints) for r in bank.references]
        print(f"{out}/: {len(bank)} references of {prep.world.runway.airport} {prep.world.runway.designator} "
              f"({prep.scenario.camera.width_px}x{prep.scenario.camera.height_px}, {args.detector}, "
              f"{min(n_kp)}-{max(n_kp)} keypoints, {-views[0].along_m:.0f}-{-views[-1].along_m:.0f} m)")
    return 0


def read_video_frame(path: str, index: int) -> np.ndarray:
    """Frame ``index`` (0-based) of a video or image folder as BGR; InputError if unreadable."""
    from vision.io import FrameSourceError, open_frames

    if index < 0:
        raise InputError("--frame", str(index), "must be >= 0")
    try:
        src = open_frames(path)
    except FrameSourceError as exc:
        raise InputError(path, "", str(exc)) from None
    with src:
        for i, frame in src:
            if i == index:
                if frame is None:
                    raise InputError(path, f"frame {index}", "cannot be decoded (corrupt); pick another")
                return frame
            if i > index:
                break
    raise InputError(path, "--frame", f"there is no frame {index} (the input has fewer frames)")


def cmd_add(args: argparse.Namespace) -> int:
    vals = parse_floats(args.roi, 8, "--roi")
    polygon = np.array(vals, dtype=np.float64).reshape(4, 2)
    bank_dir = Path(args.bank)
    existing = bank_dir.is_dir() and (bank_dir / "manifest.json").exists()
    if bank_dir.exists() and not bank_dir.is_dir():
        raise InputError("--bank", args.bank, "exists and is not a folder")
    if bank_dir.is_dir() and any(bank_dir.iterdir()) and not existing:
        raise InputError("--bank", args.bank, "is a non-empty folder that is not a reference bank")
    try:
        bank = ReferenceBank.load(bank_dir) if existing else None
    except BankError as exc:
        raise InputError("--bank", args.bank, str(exc)) from None
    if bank is not None and args.detector_given and args.detector != bank.detector_name:
        raise InputError("--detector", args.detector, f"the bank was built with {bank.detector_name!r}")
    frame = read_video_frame(args.video, args.frame)
    if bank is None:
        bank = ReferenceBank(args.detector, {}, work_scale_for(frame.shape[1]))
    shapes = {r.shape for r in bank.references}
    if shapes and frame.shape[:2] not in shapes:
        h, w = next(iter(shapes))
        raise InputError(args.video, f"frame {args.frame}", f"is {frame.shape[1]}x{frame.shape[0]} but the "
                         f"bank's references are {w}x{h}")
    name = args.name or f"{Path(args.video).stem}_f{args.frame:05d}"
    if any(r.name == name for r in bank.references):
        raise InputError("--name", name, "the bank already has a reference of this name")
    try:
        check_polygon(polygon, frame.shape[:2], "--roi")
        bank.add(frame, polygon, name)
    except BankError as exc:
        raise InputError(args.video, f"frame {args.frame}", str(exc)) from None
    bank.meta.setdefault("source", "video")
    _save_atomic(bank, bank_dir, {name: frame}, keep_images=True)
    if not args.quiet:
        print(f"{bank_dir}/: added {name} ({len(bank.references[-1].keypoints)} keypoints); {len(bank)} references")
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register ``references build`` and ``references add``."""
    ref = sub.add_parser("references", help="build or extend the vision pipeline's reference bank",
                         description="Reference banks: images of one runway with its polygon marked, "
                         "features cached (the feature-matching stage of the vision pipeline).")
    rsub = ref.add_subparsers(dest="references_command", metavar="ACTION", required=True)
    b = rsub.add_parser("build", help="render references along a scenario's approach and save the bank",
                        description="Render COUNT frames of the scenario's runway on its approach (clear "
                        "daylight, the scenario's camera and seed), distances spread from --far to --near, and "
                        "save the bank (manifest.json, features.npz, images/).")
    b.add_argument("scenario", help="scenario YAML file, or the name of a shipped one")
    b.add_argument("--count", type=int, default=12, metavar="N", help="number of references (default 12)")
    b.add_argument("--out", required=True, metavar="DIR", help="bank folder to write")
    b.add_argument("--detector", default="surf", help="feature detector: surf (default), sift or orb")
    b.add_argument("--near", type=float, default=DEFAULT_NEAR_M, metavar="M", help="nearest distance (m)")
    b.add_argument("--far", type=float, default=DEFAULT_FAR_M, metavar="M", help="farthest distance (m)")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    b.add_argument("--overwrite", action="store_true", help="replace a non-empty folder that is not a bank")
    b.add_argument("--quiet", action="store_true")
    b.set_defaults(func=cmd_build)
    a = rsub.add_parser("add", help="add a frame of a real video, with its runway polygon, to a bank",
                        description="Add frame N of VIDEO (a video file or image folder) with the runway polygon "
                        "the operator marked (near-left, near-right, far-right, far-left, in pixels) to the bank "
                        "at --bank (created when it does not exist).")
    a.add_argument("video", help="video file or folder of images")
    a.add_argument("--frame", type=int, required=True, metavar="N", help="frame index (0-based)")
    a.add_argument("--roi", required=True, metavar="x1,y1,x2,y2,x3,y3,x4,y4",
                   help="runway corners near-left, near-right, far-right, far-left (px)")
    a.add_argument("--bank", required=True, metavar="DIR", help="bank folder (created if missing)")
    a.add_argument("--detector", default=None, help="detector of a new bank (default surf)")
    a.add_argument("--name", default=None, help="reference name (default <video>_fNNNNN)")
    a.add_argument("--quiet", action="store_true")
    a.set_defaults(func=_cmd_add_defaults)


def _cmd_add_defaults(args: argparse.Namespace) -> int:
    args.detector_given = args.detector is not None
    args.detector = args.detector or "surf"
    if args.detector not in DETECTORS:
        raise InputError("--detector", args.detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    return cmd_add(args)


from sitl.cli_common import run_main  # noqa: E402 - kept importable from here for cli_onboard


def main(argv: list[str] | None = None) -> int:
    """``references build`` and ``references add`` on their own (``python -m sitl.cli_references``)."""
    return run_main(add_subcommands, argv)


if __name__ == "__main__":
    raise SystemExit(main())
