"""Reference banks for the vision pipeline: rendered along a scenario's approach, or picked by an
operator from a real video.

- :func:`build_bank` (``references build SCENARIO --count 12 --out DIR``) renders
  ``count`` frames of the
  scenario's runway from the approach (distances spread geometrically between ``--near`` and
  ``--far``, small lateral and vertical jitter from the scenario seed), marks the runway polygon
  from the same camera model the renderer uses (near-left, near-right, far-right, far-left:
  threshold to opposite threshold, as ``scenes.truth`` gives its corners), and saves the bank.
- :func:`add_video_frame` (``references add VIDEO --frame N --roi x1,y1,...,x4,y4 --bank DIR``) adds
  one frame of a real video with an operator-drawn polygon to a bank (created if it does not exist).
- :func:`build_reference_bank` does the rendering for runs, cached in the user's cache directory
  under a hash of everything the images depend on (the code that draws and describes them
  included), so a bank is built once per airport, runway and camera; sweep workers that need the
  same bank at once wait on a lock while one of them builds it, and a half-built bank is never read.

A nose camera's banks carry the nose as their view mask (``bridge.view_mask_for``), so neither the
references nor the frames matched against them have features on the airframe.

References are rendered in clear daylight by default whatever the scenario's weather (they stand
for the survey images taken before the flight), with the scenario's seed, so the procedural
surroundings match what the camera sees in the run. ``vision.bank_conditions`` renders each view
once per listed condition instead (:data:`CONDITIONS`: clear, fog, night, rain, or the scenario's
own weather), so the bank holds the runway as it looks in the weather the module expects; a view
farther out than a condition's visibility is left out of that condition (it would show only fog).
``vision.contrast`` sets the bank's contrast normalisation (vision.references.normalise_contrast).
Both are in the cache key.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import json
import math
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from scenes.geometry import project_points
from scenes.renderer import Renderer
from scenes.truth import runway_corners_enu
from sitl.bridges import scenes as bridge
from sitl.config import paths
from sitl.config.defaults import BANK_FAR_M, BANK_NEAR_M, DETECTORS
from sitl.config.scenario import Scenario, Scene, Weather
from sitl.errors import InputError
from sitl.output.atomic import staged_folder
from sitl.world.model import World, scenario_relative
from sitl.world.setup import Prepared
from sitl.world.terrain import auto_sea_km
from vision.references import BankError, ReferenceBank, check_mask, check_polygon

__all__ = ["ReferenceView", "add_video_frame", "bank_cache_key", "bank_range", "build_bank", "build_reference_bank",
           "check_views", "layout_meta", "read_view_mask", "reference_views", "render_references"]

CACHE_VERSION = 3  # bump when the bank format changes (code changes are hashed in by code_version)
DEFAULT_NEAR_M, DEFAULT_FAR_M = BANK_NEAR_M, BANK_FAR_M


# The weathers a bank can be rendered in. fog: the 1.2 km fog of the paper-tables sweep; night: the
# scenario's sky at night (runway lights on); rain: moderate rain under cloud. Each is a complete
# Weather (the scenario's runway surface is kept) so the bank does not change with unrelated fields.
CONDITIONS: dict[str, dict[str, object]] = {
    "clear": {},
    "fog": {"visibility_m": 1200.0, "overcast": 0.6},
    "night": {"night": True},
    "rain": {"rain": 0.6, "overcast": 0.8, "visibility_m": 5000.0},
}


def condition_weather(scenario: Scenario, condition: str) -> Weather:
    """The weather references of ``condition`` are rendered in (``"scenario"``: the scenario's own)."""
    if condition == "scenario":
        return scenario.weather
    if condition not in CONDITIONS:
        raise InputError("vision.bank_conditions", condition,
                         f"unknown condition; choose from {', '.join([*CONDITIONS, 'scenario'])}")
    return Weather(runway_surface=scenario.weather.runway_surface, **CONDITIONS[condition])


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
                      renderer: Renderer, weather: Weather | None = None,
                      source: str | Path | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """BGR images and polygons of the views (``weather``, default clear daylight; the scenario's seed,
    camera and scene: class, lights, assets, terrain and imagery, paths relative to ``source``)."""
    airport = bridge.airport_for(world, scenario.seed, scenario.weather.runway_surface,
                                 scene=scenario.scene, source=source)
    intr = bridge.intrinsics_for(scenario.camera)
    weather = bridge.weather_for(weather or Weather(), scenario.seed)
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


# Source files whose code shapes a rendered bank: the scene and its drawing, the camera model, the
# feature detectors and the bank format. Their contents are hashed into the cache key.
_CODE_PACKAGES = ("scenes", "vision")
_CODE_FILES = {"vision": ("references.py", "features.py", "surf.py", "_surf_hessian.py", "_surf_descriptor.py")}
_HALL_FILES = ("bridges/scenes.py", "bridges/camera.py", "bridges/references.py")


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of the code that draws and describes reference images (any change rebuilds banks)."""
    import importlib.util

    h = hashlib.sha256()
    for pkg in _CODE_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        root = Path(spec.origin).parent if spec and spec.origin else None
        if root is None:
            continue
        names = _CODE_FILES.get(pkg)
        files = [root / n for n in names] if names else sorted(root.glob("*.py"))
        for f in files:
            if f.is_file():
                h.update(f.name.encode())
                h.update(f.read_bytes())
    hall = Path(__file__).resolve().parents[1]
    for rel in _HALL_FILES:
        h.update(rel.encode())
        h.update((hall / rel).read_bytes())
    return h.hexdigest()[:16]


def _scene_doc(world: World, scenario: Scenario, source: str | Path | None) -> dict | None:
    """The scene block and the files it names (size and time stamp), or None for the default scene
    drawn on flat ground without the sea (whose banks keep their earlier keys, as does ``water: off``
    on it: the same pictures). With ``water: auto`` at a coastal airport the coast table's distance
    is in the key, since the sea is drawn there."""
    scene = scenario.scene
    sea_km = auto_sea_km(world, scene)
    if scene.model_copy(update={"water": "auto"}) == Scene() and scene.water != "on" and sea_km is None:
        return None
    doc = scene.model_dump(mode="json")
    if sea_km is not None:
        doc["nearest_sea_km"] = sea_km
    files = {}
    for name in (scene.elevation, scene.imagery, *(a.path for a in scene.assets)):
        if name and source is not None:
            path = scenario_relative(name, Path(source))
            st = path.stat() if path.exists() else None
            files[name] = [st.st_size, st.st_mtime_ns] if st else None
    doc["files"] = files
    return doc


def bank_cache_key(world: World, scenario: Scenario, count: int, detector: str, near_m: float = DEFAULT_NEAR_M,
                   far_m: float = DEFAULT_FAR_M, source: str | Path | None = None) -> str:
    """Hash of everything a rendered bank depends on: runway, camera, seed, glide path, detector,
    range, the scene (with the files it names, beside ``source``), and the code that renders and
    describes it."""
    rw = world.runway
    doc = {
        "v": CACHE_VERSION, "code": code_version(),
        "runway": [rw.airport, rw.designator, rw.threshold_lat_deg, rw.threshold_lon_deg, rw.elevation_m,
                   rw.heading_deg, rw.length_m, rw.width_m, rw.displaced_threshold_m, rw.surface, rw.source],
        "surface": scenario.weather.runway_surface,
        "camera": scenario.camera.model_dump(mode="json"),
        "approach": [scenario.approach.glideslope_deg, scenario.approach.aim_point_m],
        "seed": int(scenario.seed),
        "count": int(count), "detector": detector, "range": [float(near_m), float(far_m)],
    }
    v = scenario.vision
    if v.contrast != "none" or tuple(v.bank_conditions) != ("clear",):  # the default keeps its old keys
        doc["contrast"] = v.contrast
        doc["conditions"] = [[c, condition_weather(scenario, c).model_dump(mode="json")] for c in v.bank_conditions]
    scene = _scene_doc(world, scenario, source)
    if scene is not None:
        doc["scene"] = scene
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def default_cache_dir() -> Path:
    return paths.cache_dir("references")


@contextlib.contextmanager
def _locked(lock_path: Path):  # noqa: ANN202 - a context manager
    """An exclusive lock (flock) on ``lock_path``: one builder at a time per bank; the lock goes
    with the process if it dies."""
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a+b") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _load_cached(target: Path, detector: str, contrast: str = "none") -> ReferenceBank | None:
    if not (target / "manifest.json").exists():
        return None
    try:
        return ReferenceBank.load(target, detector=detector, contrast=contrast)
    except BankError:
        shutil.rmtree(target, ignore_errors=True)  # a broken cache is rebuilt, not trusted
        return None


def build_reference_bank(
    prep: Prepared,
    count: int = 12,
    detector: str = "surf",
    cache_dir: str | Path | None = None,
    renderer: Renderer | None = None,
    near_m: float | None = None,
    far_m: float | None = None,
    use_cache: bool = True,
) -> ReferenceBank:
    """The scenario's rendered reference bank, from the cache (``cache_dir``, default the user's
    cache directory) when built there before, else built and saved there. Processes that need the
    same bank at once take a lock: one builds, the others load what it saved. ``near_m``/``far_m``
    default to the scenario's ``vision.bank_near_m``/``bank_far_m``."""
    world, scenario = prep.world, prep.scenario
    near_m, far_m = bank_range(scenario, near_m, far_m)
    if detector not in DETECTORS:
        raise InputError("--detector", detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    if not use_cache:
        return _render_bank(world, scenario, count, detector, near_m, far_m, renderer, key=None,
                            source=prep.source)[0]
    key = bank_cache_key(world, scenario, count, detector, near_m, far_m, prep.source)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    target = root / key
    contrast = scenario.vision.contrast
    bank = _load_cached(target, detector, contrast)  # the common case: no lock needed to read a finished bank
    if bank is not None:
        return bank
    with _locked(root.with_name(f"{root.name}.locks") / f"{key}.lock"):  # beside the banks, not among them
        bank = _load_cached(target, detector, contrast)  # built by another process while we waited
        if bank is not None:
            return bank
        bank, images = _render_bank(world, scenario, count, detector, near_m, far_m, renderer, key, prep.source)
        save_bank(bank, target, images)
    return bank


def bank_dir_for(prep: Prepared, count: int, detector: str, cache_dir: str | Path | None = None) -> Path:
    """Where :func:`build_reference_bank` keeps the scenario's bank (its range the scenario's)."""
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    near_m, far_m = bank_range(prep.scenario)
    return root / bank_cache_key(prep.world, prep.scenario, count, detector, near_m, far_m, source=prep.source)


def bank_range(scenario: Scenario, near_m: float | None = None, far_m: float | None = None) -> tuple[float, float]:
    """The bank's nearest and farthest views: those given, else the scenario's."""
    v = scenario.vision
    return (float(v.bank_near_m if near_m is None else near_m), float(v.bank_far_m if far_m is None else far_m))


def _render_bank(world: World, scenario: Scenario, count: int, detector: str, near_m: float, far_m: float,
                 renderer: Renderer | None, key: str | None,
                 source: str | Path | None = None) -> tuple[ReferenceBank, dict[str, np.ndarray]]:
    views = reference_views(scenario, count, near_m, far_m)
    conditions = tuple(scenario.vision.bank_conditions)
    images, polygons, names, kept = [], [], [], []
    for cond in conditions:
        weather = condition_weather(scenario, cond)
        # a view beyond the visibility shows fog only: no features of the runway to match
        cview = [v for v in views if -v.along_m <= weather.visibility_m] or views[-1:]
        imgs, polys = render_references(world, scenario, cview, renderer or _shared_renderer(), weather, source)
        images += imgs
        polygons += polys
        tag = "" if conditions == ("clear",) else f"_{cond}"
        names += [f"ref{len(kept) + i:02d}_{-v.along_m:.0f}m{tag}" for i, v in enumerate(cview)]
        kept += [(v, cond) for v in cview]
    rw = world.runway
    meta = {"airport": rw.airport, "runway": rw.designator, "source": "rendered", "scenario": scenario.name,
            "width_px": scenario.camera.width_px, "height_px": scenario.camera.height_px,
            "hfov_deg": scenario.camera.hfov_deg, "cache_key": key, "build_id": uuid.uuid4().hex,
            "views": [[v.along_m, v.cross_m, v.height_m] for v, _ in kept], **layout_meta(world)}
    if conditions != ("clear",):
        meta["conditions"] = [c for _, c in kept]
    try:
        bank = ReferenceBank.build(images, polygons, detector=detector, names=names, meta=meta,
                                   work_scale=work_scale_for(scenario.camera.width_px),
                                   contrast=scenario.vision.contrast, mask=bridge.view_mask_for(scenario.camera))
    except BankError as exc:
        raise InputError(scenario.name, "references", str(exc)) from None
    return bank, dict(zip(names, images, strict=True))


def layout_meta(world: World) -> dict[str, object]:
    """The bank meta's ``threshold`` (the landing threshold, surveyed) and ``layout`` (the airport's
    other runways in the landing runway's frame: right of its centreline and along it, their landing
    direction against its own), as vision.layout reads them."""
    rw = world.runway
    h = math.radians(rw.heading_deg)
    layout = []
    for other in bridge.other_runways(world):
        east, north = other.threshold_enu_m[0], other.threshold_enu_m[1]
        layout.append({
            "designator": other.designator,
            "lateral_offset_m": round(east * math.cos(h) - north * math.sin(h), 2),
            "along_offset_m": round(east * math.sin(h) + north * math.cos(h), 2),
            "heading_deg_relative": round((other.heading_deg - rw.heading_deg + 180.0) % 360.0 - 180.0, 3),
        })
    return {"threshold": {"lat_deg": rw.threshold_lat_deg, "lon_deg": rw.threshold_lon_deg,
                          "heading_deg": rw.heading_deg}, "layout": layout}


def work_scale_for(width_px: int) -> float:
    """Feature detection scale for a frame width: frames are detected at about 640 px wide (the
    re-detection budget at 1280x720 is met at 0.5; smaller frames keep every pixel)."""
    return min(1.0, 640.0 / float(width_px))


def save_bank(bank: ReferenceBank, target: Path, images: dict[str, np.ndarray], keep_images: bool = False) -> None:
    """Save the bank and ``images`` (name -> BGR, under ``images/``; with ``keep_images`` the images
    already in ``target/images`` too) as one folder, swapped into place whole."""
    with staged_folder(target) as staging:
        bank.save(staging)
        if keep_images and (target / "images").is_dir():
            shutil.copytree(target / "images", staging / "images")
        (staging / "images").mkdir(exist_ok=True)
        for name, img in images.items():
            if not cv2.imwrite(str(staging / "images" / f"{name}.png"), img):
                raise OSError(f"could not write {staging / 'images' / name}.png")


def _shared_renderer() -> Renderer:
    from sitl.bridges.renderer import shared_renderer

    return shared_renderer()


def check_views(prep: Prepared, views: list[ReferenceView], source: str) -> None:
    """Every view must see the whole runway in front of the camera (InputError otherwise)."""
    sc = prep.scenario
    for v in views:
        state = bridge.state_at(prep.world, v.along_m, v.cross_m, v.height_m, pitch_deg=v.pitch_deg)
        try:
            check_polygon(_polygon_px(prep.world, sc, state), (sc.camera.height_px, sc.camera.width_px))
        except (ValueError, BankError) as exc:
            raise InputError(source, "camera", f"the runway is not in view {-v.along_m:.0f} m out: {exc}") from None


def _check_bank_folder(out: Path, option: str, overwrite: bool = False) -> bool:
    """True when ``out`` already holds a bank; InputError when it is something else."""
    if out.exists() and not out.is_dir():
        raise InputError(option, str(out), "exists and is not a folder")
    existing = out.is_dir() and (out / "manifest.json").exists()
    if out.is_dir() and any(out.iterdir()) and not existing and not overwrite:
        raise InputError(option, str(out), "is a non-empty folder that is not a reference bank"
                         + (" (use --overwrite)" if option == "--out" else ""))
    return existing


def build_bank(prep: Prepared, out: Path, count: int = 12, detector: str = "surf", near_m: float | None = None,
               far_m: float | None = None, overwrite: bool = False) -> tuple[ReferenceBank, list[ReferenceView]]:
    """Render a bank along the scenario's approach into the folder ``out`` (every view is checked
    first; nothing is written on bad input). ``near_m``/``far_m``: the scenario's by default."""
    out = Path(out)
    near_m, far_m = bank_range(prep.scenario, near_m, far_m)
    _check_bank_folder(out, "--out", overwrite)
    if detector not in DETECTORS:
        raise InputError("--detector", detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    _check_count_range(count, near_m, far_m)
    views = reference_views(prep.scenario, count, near_m, far_m)
    check_views(prep, views, str(prep.source))
    bank, images = _render_bank(prep.world, prep.scenario, count, detector, near_m, far_m, None, key=None,
                                source=prep.source)
    save_bank(bank, out, images)
    return bank, views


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


def _open_bank_to_extend(bank_dir: Path, detector: str | None) -> ReferenceBank | None:
    """The bank at ``bank_dir`` to add references to (None: a new one goes there), checking that
    the folder is a bank or empty and that ``detector`` (when given) is known and the bank's own."""
    existing = _check_bank_folder(bank_dir, "--bank")
    if detector is not None and detector not in DETECTORS:
        raise InputError("--detector", detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    try:
        bank = ReferenceBank.load(bank_dir) if existing else None
    except BankError as exc:
        raise InputError("--bank", str(bank_dir), str(exc)) from None
    if bank is not None and detector is not None and detector != bank.detector_name:
        raise InputError("--detector", detector, f"the bank was built with {bank.detector_name!r}")
    return bank


def read_view_mask(path: str | Path, shape: tuple[int, int], bank: ReferenceBank | None) -> np.ndarray:
    """The view mask image at ``path`` (grey or colour; non-zero where the world is seen, 0 on the
    airframe) for a new bank whose frames are ``shape`` (H, W). InputError names the file."""
    p = Path(path)
    if bank is not None:
        raise InputError("--mask", str(p), "the bank exists; its view mask is set when the bank is created")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) if p.is_file() else None
    if img is None:
        raise InputError("--mask", str(p), "is not a readable image (PNG: white where the world is seen, "
                         "black on the airframe)")
    if img.shape[:2] != tuple(shape[:2]):
        raise InputError("--mask", str(p), f"is {img.shape[1]}x{img.shape[0]}; the video's frames are "
                         f"{shape[1]}x{shape[0]}")
    try:
        return check_mask(img, str(p))
    except BankError as exc:
        raise InputError("--mask", str(p), str(exc)) from None


def add_video_frame(video: str, frame_index: int, polygon: np.ndarray, bank_dir: Path, detector: str | None = None,
                    name: str | None = None, mask: str | Path | None = None) -> tuple[ReferenceBank, str]:
    """Add frame ``frame_index`` of ``video`` with the operator's runway polygon (near-left,
    near-right, far-right, far-left, px) to the bank at ``bank_dir`` (created when missing, with the
    view mask image ``mask`` when given)."""
    bank_dir = Path(bank_dir)
    bank = _open_bank_to_extend(bank_dir, detector)
    frame = read_video_frame(video, frame_index)
    view = None if mask is None else read_view_mask(mask, frame.shape[:2], bank)
    if bank is None:
        bank = ReferenceBank(detector or "surf", {}, work_scale_for(frame.shape[1]), mask=view)
    shapes = {r.shape for r in bank.references}
    if shapes and frame.shape[:2] not in shapes:
        h, w = next(iter(shapes))
        raise InputError(video, f"frame {frame_index}", f"is {frame.shape[1]}x{frame.shape[0]} but the "
                         f"bank's references are {w}x{h}")
    name = name or f"{Path(video).stem}_f{frame_index:05d}"
    if any(r.name == name for r in bank.references):
        raise InputError("--name", name, "the bank already has a reference of this name")
    try:
        check_polygon(np.asarray(polygon, np.float64).reshape(4, 2), frame.shape[:2], "--roi")
        bank.add(frame, np.asarray(polygon, np.float64).reshape(4, 2), name)
    except BankError as exc:
        raise InputError(video, f"frame {frame_index}", str(exc)) from None
    bank.meta.setdefault("source", "video")
    save_bank(bank, bank_dir, {name: frame}, keep_images=True)
    return bank, name


# A bank from an earlier flight's video: corners marked in a CSV -------------------------------------

CORNER_COLUMNS = ("frame", "x1", "y1", "x2", "y2", "x3", "y3", "x4", "y4")


def read_corners_csv(path: str | Path) -> list[tuple[int, np.ndarray]]:
    """``(frame, (4, 2) polygon)`` rows of a corners CSV: a header ``frame,x1,y1,x2,y2,x3,y3,x4,y4``
    (corners near-left, near-right, far-right, far-left, px; extra columns are ignored; ``#`` starts
    a comment line), one marked frame a row, frames increasing. InputError names the file and line."""
    import csv

    p = Path(path)
    if not p.is_file():
        raise InputError(str(p), "", "does not exist or is not a file (the corners CSV)")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(p), "", f"unreadable ({exc})") from None
    lines = [(n, ln) for n, ln in enumerate(text.splitlines(), 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(str(p), "", f"is empty; expected a header {','.join(CORNER_COLUMNS)} and one row a frame")
    reader = csv.reader([ln for _, ln in lines])
    header = [h.strip().lower() for h in next(reader)]
    missing = [c for c in CORNER_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{p}:{lines[0][0]}", "header", f"lacks column(s) {', '.join(missing)}; expected "
                         f"{','.join(CORNER_COLUMNS)}")
    col = {c: header.index(c) for c in CORNER_COLUMNS}
    rows: list[tuple[int, np.ndarray]] = []
    for (n, _), rec in zip(lines[1:], reader, strict=True):
        where = f"{p}:{n}"
        if len(rec) < len(header):
            raise InputError(where, "row", f"has {len(rec)} fields, the header {len(header)}")
        try:
            frame = int(rec[col["frame"]])
        except ValueError:
            raise InputError(where, "frame", f"{rec[col['frame']]!r} is not a whole frame number") from None
        if frame < 0:
            raise InputError(where, "frame", f"{frame} must be >= 0")
        vals = []
        for c in CORNER_COLUMNS[1:]:
            try:
                v = float(rec[col[c]])
            except ValueError:
                raise InputError(where, c, f"{rec[col[c]]!r} is not a number (pixels)") from None
            if not math.isfinite(v):
                raise InputError(where, c, f"{v} is not finite")
            vals.append(v)
        if rows and frame <= rows[-1][0]:
            raise InputError(where, "frame", f"{frame} after {rows[-1][0]}: list each frame once, in increasing order")
        rows.append((frame, np.array(vals, np.float64).reshape(4, 2)))
    if not rows:
        raise InputError(str(p), "", "has a header but no marked frame")
    return rows


def bank_from_video(video: str, corners_csv: str | Path, bank_dir: Path, detector: str | None = None,
                    contrast: str = "none", mask: str | Path | None = None) -> tuple[ReferenceBank, list[str]]:
    """Add every frame the corners CSV marks in ``video`` to the bank at ``bank_dir`` (created when
    missing, with the view mask image ``mask`` when given), in one pass over the video; every row
    is checked before anything is written."""
    from vision.io import FrameSourceError, open_frames

    bank_dir = Path(bank_dir)
    if detector is not None and detector not in DETECTORS:  # before reading the CSV, as before
        raise InputError("--detector", detector, f"unknown detector; choose one of {', '.join(DETECTORS)}")
    rows = read_corners_csv(corners_csv)
    bank = _open_bank_to_extend(bank_dir, detector)
    wanted = dict(rows)
    frames: dict[int, np.ndarray] = {}
    try:
        src = open_frames(video)
    except FrameSourceError as exc:
        raise InputError(video, "", str(exc)) from None
    with src:
        for i, frame in src:
            if i in wanted:
                if frame is None:
                    raise InputError(video, f"frame {i}", "cannot be decoded (corrupt); mark another")
                frames[i] = frame
            if i >= rows[-1][0]:
                break
    absent = [f for f, _ in rows if f not in frames]
    if absent:
        raise InputError(str(corners_csv), "frame", f"{absent[0]}: the video has no such frame "
                         f"({len(frames)} of {len(rows)} marked frames found)")
    first = frames[rows[0][0]]
    view = None if mask is None else read_view_mask(mask, first.shape[:2], bank)
    if bank is None:
        bank = ReferenceBank(detector or "surf", {}, work_scale_for(first.shape[1]), contrast=contrast, mask=view)
    size = bank.references[0].shape if bank.references else first.shape[:2]
    names, images = [], {}
    for f, poly in rows:
        img = frames[f]
        if img.shape[:2] != tuple(size):
            raise InputError(video, f"frame {f}", f"is {img.shape[1]}x{img.shape[0]} but the bank's references "
                             f"are {size[1]}x{size[0]}")
        name = f"{Path(video).stem}_f{f:05d}"
        if any(r.name == name for r in bank.references):
            raise InputError(str(corners_csv), "frame", f"{f}: the bank already has a reference {name!r}")
        try:
            check_polygon(poly, img.shape[:2], f"{corners_csv}: frame {f} corners")
            bank.add(img, poly, name)
        except BankError as exc:
            raise InputError(video, f"frame {f}", str(exc)) from None
        names.append(name)
        images[name] = img
    bank.meta.setdefault("source", "video")
    bank.meta.setdefault("videos", [])
    if str(video) not in bank.meta["videos"]:
        bank.meta["videos"].append(str(video))
    save_bank(bank, bank_dir, images, keep_images=True)
    return bank, names


def write_cross_match(bank: ReferenceBank, bank_dir: Path) -> dict:
    """The cross-match report of ``bank`` (vision.bank_check) as ``cross_match.json`` and
    ``cross_match.html`` in ``bank_dir``; returns the JSON document."""
    import html

    from sitl.output.atomic import atomic_write
    from vision.bank_check import cross_match

    cm = cross_match(bank)
    doc = cm.as_dict()
    atomic_write(Path(bank_dir) / "cross_match.json", json.dumps(doc, indent=1) + "\n")
    n = len(cm.names)
    cell = {(p.frame, p.reference): p for p in cm.pairs}
    head = "".join(f"<th>{html.escape(nm)}</th>" for nm in cm.names)
    body = []
    for i, nm in enumerate(cm.names):
        tds = []
        for j in range(n):
            if i == j:
                tds.append("<td class=self>-</td>")
                continue
            p = cell[(i, j)]
            cls = "ok" if p.accepted and (p.iou or 0) >= 0.7 else ("weak" if p.accepted else "no")
            iou = "" if p.iou is None else f"<br>IoU {p.iou:.2f}"
            tds.append(f"<td class={cls} title=\"{html.escape(p.reason)}\">{p.inliers}/{p.matches}{iou}</td>")
        best = cm.leave_one_out(i)
        found = "not found by the others" if best is None else \
            f"{html.escape(cm.names[best.reference])}: {best.inliers} inliers, IoU {best.iou or 0:.2f}"
        body.append(f"<tr><th>{html.escape(nm)}</th>{''.join(tds)}<td>{found}</td></tr>")
    page = f"""<!doctype html><meta charset=utf-8><title>Cross-match: {html.escape(str(bank_dir))}</title>
<style>body{{font:14px sans-serif}} td,th{{border:1px solid #ccc;padding:3px 6px;text-align:center}}
table{{border-collapse:collapse}} .ok{{background:#c8f0c8}} .weak{{background:#f6e7a8}} .no{{background:#f3c4c4}}
.self{{background:#eee}}</style>
<h1>Reference cross-match</h1>
<p>{cm.found} of {n} references are found by the others ({html.escape(bank.detector_name)}, leave-one-out).
Row: the reference as a frame; column: the reference matched into it. Cell: homography inliers / ratio-test
matches, and the IoU of the column's polygon carried into the row's view with the row's marked polygon
(green: accepted, IoU &ge; 0.7; yellow: accepted, lower IoU; red: rejected, hover for the reason).</p>
<table><tr><th>frame \\ reference</th>{head}<th>leave-one-out</th></tr>
{chr(10).join(body)}
</table>
"""
    atomic_write(Path(bank_dir) / "cross_match.html", page)
    return doc
