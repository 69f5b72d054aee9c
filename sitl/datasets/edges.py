"""Training and evaluation data for the runway edge detector, rendered with exact segmentations.

Every sample is a rendered approach frame cut the way the onboard edge stage sees it: the runway
RoI (the truth corners, jittered as a tracker would place them, grown by a random margin) cropped
and resized by :func:`vision.edges.crop_roi` itself, so the scale matches flight (256 px long side,
at most 2x upscale); a share of the frames also give a whole-frame sample (``full_frame_px`` long).

Segmentation = the renderer's id buffer, cut and resized (nearest) exactly like the image; the
ground-truth boundaries are where ids change (``vision.sf.evaluate.boundaries``). Decisions:

- ``MARKING`` is merged into ``RUNWAY`` by default (``merge_markings=True``): the ground truth is
  the outline of every surface (runway, grass, taxiway, apron, sky...), which is what the line
  stage after the edge detector looks for; threshold bars, designators and aiming points are paint
  on the runway, i.e. clutter for the sideline fit. A learnt detector can be taught to ignore them,
  Canny cannot -- so this choice favours the forest, and ``eval-edges --markings keep`` reports the
  other definition too (paint edges counted as boundaries).
- Light sprites do not write the id buffer (their squares hold 255, 0 or stale ids on alternate
  rows, and at night or in fog the glow squares cover much of the runway), so the ids come from a second
  draw of the same pose with the runways unlit (``lighted=False`` removes the lamps and nothing
  else), and the image from the lit draw. ``segmentation_from_ids`` also fills any sprite pixel
  left (every 255; SKY with non-sky within 2 rows above and below) from the nearest other pixel.
  The ids draw keeps the lamps' fittings and every surrounding (``Airport.lamps=False`` only puts
  the lamps out), so both draws show the same scene.
- Runway furniture and paint have their own ids (SHOULDER, PAD, TAXIWAY_PAINT; LIGHT for lamps
  when they are drawn): ``relabel`` merges any of them into another class, e.g.
  ``(("SHOULDER", "RUNWAY"), ("PAD", "RUNWAY"), ("TAXIWAY_PAINT", "TAXIWAY"))`` to count only the
  paved outline, or into ``NEAREST`` (each pixel takes the nearest other surface: paint becomes
  what it is painted on); with no relabel each is its own class, so its outline is a boundary.
  ``CLASS_PRESETS`` names the choices ``train-edges`` / ``eval-edges --classes`` offer.
- The airframe is not drawn (belly mount), as in the LARD datasets.

Poses, weather and crops are all drawn from one ``SeedSequence(seed)``; the same config gives the
same bytes. Airports are held out whole: ``TRAIN_AIRPORTS`` and ``EVAL_AIRPORTS`` do not overlap.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace

import cv2
import numpy as np
from scipy import ndimage

from scenes.renderer import Renderer
from scenes.types import Airport, CameraIntrinsics, CameraModel, SurfaceId
from scenes.types import Weather as SceneWeather
from sitl.bridges import scenes as bridge
from sitl.datasets.lard import WEATHER_CLASSES, ApproachCone, DatasetConfig, PlannedImage, plan
from sitl.errors import InputError
from sitl.world import runway_data as data
from sitl.world.model import World, runway_from_ourairports
from vision.edges import EdgeConfig, crop_roi
from vision.geometry import polygon_bbox
from vision.types import Roi

# Held out by airport: nothing of an evaluation airport (layout, runway, surroundings) is trained on.
TRAIN_AIRPORTS: tuple[str, ...] = ("EGFD", "KSEA", "EGNS", "LFPG", "EDDF", "KSFO", "LEMD", "EGKK", "LFBO", "KJFK")
EVAL_AIRPORTS: tuple[str, ...] = ("EGHF", "KBFI", "EHAM", "EGLL")
EDGE_WEATHER: tuple[str, ...] = ("clear", "overcast", "fog", "rain", "snow", "dusk", "night")
# Frames per airport and weather class for training: adverse visibility and light weigh more.
TRAIN_WEATHER: tuple[tuple[str, int], ...] = (
    ("clear", 3), ("overcast", 2), ("fog", 4), ("rain", 3), ("snow", 4), ("dusk", 4), ("night", 4),
)
LIGHT_ID = 255  # what light sprites leave in the id buffer (not a SurfaceId)
NEAREST = "NEAREST"  # relabel target: the pixel takes the nearest pixel of another surface
MIN_RUNWAY_M = 800.0
MIN_CROP_PX = 40


@dataclass(frozen=True)
class ClassPreset:
    """What counts as a boundary: ``merge_markings`` and the ``relabel`` pairs of a named choice."""

    merge_markings: bool
    relabel: tuple[tuple[str, str], ...]
    description: str


# The pipeline fits the runway's sidelines and threshold, i.e. the outline of the landing surface
# itself, which on a shouldered runway is the runway|shoulder edge. ``surface`` (the default) teaches
# the forest exactly that: shoulders and pads (blast/turn pads, stopways: paved but not for landing)
# count as the grass beyond them, so the runway|shoulder and runway|pad edges stay boundaries while the
# shoulder's and pad's own outer edges (a second, parallel line 7.5 m out that a sideline fit could take)
# do not; paint (runway and taxiway/pad chevrons) and lamp fittings take the surface they lie on.
CLASS_PRESETS: dict[str, ClassPreset] = {
    "surface": ClassPreset(True, (("TAXIWAY_PAINT", NEAREST), ("SHOULDER", "GRASS"), ("PAD", "GRASS")),
                           "the landing surface's outline: runway paint merged into the runway, taxiway paint "
                           "into what it is painted on, shoulders and pads into the grass beyond them"),
    "furniture": ClassPreset(True, (), "runway paint merged into the runway; shoulders, pads and taxiway paint "
                             "each their own segment (the data's default before presets)"),
    "separate": ClassPreset(False, (), "every surface its own segment: shoulders, pads, runway paint and "
                            "taxiway paint each give boundaries"),
}
DEFAULT_CLASSES = "surface"


def class_preset(name: str) -> ClassPreset:
    """The named ``CLASS_PRESETS`` entry (InputError naming the choices for any other)."""
    if name not in CLASS_PRESETS:
        raise InputError("--classes", name, f"unknown class preset; choose from {', '.join(CLASS_PRESETS)}")
    return CLASS_PRESETS[name]


@dataclass(frozen=True)
class EdgeDataConfig:
    """What to render. ``weather``: (class, frames per airport); ``scale`` multiplies the counts."""

    airports: tuple[str, ...] = TRAIN_AIRPORTS
    weather: tuple[tuple[str, int], ...] = TRAIN_WEATHER
    scale: int = 1
    seed: int = 0
    width_px: int = 1280
    height_px: int = 720
    hfov_deg: float = 60.0
    cone: ApproachCone = ApproachCone(along_track_nm=(0.08, 2.0), vertical_path_angle_deg=(2.5, 10.0))
    full_frame_frac: float = 0.2  # share of frames that also give a whole-frame sample
    full_frame_px: int = 320  # long side of a whole-frame sample
    margin_frac: tuple[float, float] = (0.06, 0.3)  # RoI box growth, each side (the pipeline: 0.12)
    corner_jitter_frac: float = 0.04  # RoI corner error, as a fraction of the box's long side
    noise_sigma: tuple[float, float] = (0.0, 2.5)  # sensor noise, grey levels
    work_size_px: int = 256
    merge_markings: bool = True
    relabel: tuple[tuple[str, str], ...] = ()  # (from, to) SurfaceId names merged in the segmentation
    runways_per_airport: int = 2  # runway ends flown per airport (each is a scene to build)
    scene_seed: int = 1  # places the procedural surroundings; fixed, so a new seed reuses built scenes

    def __post_init__(self) -> None:
        unknown = [w for w, _ in self.weather if w not in WEATHER_CLASSES or w == "scenario"]
        if unknown or not self.weather:
            raise InputError("edges data", "weather", f"unknown weather class(es) {unknown}; "
                             f"available: {', '.join(EDGE_WEATHER)}")
        if any(n < 0 for _, n in self.weather) or self.scale < 1 or self.runways_per_airport < 1:
            raise InputError("edges data", "weather", "frame counts must be >= 0, scale and runways >= 1")
        if not self.airports:
            raise InputError("edges data", "airports", "no airport given")
        names = set(SurfaceId.__members__)
        bad = [p for p in self.relabel if len(p) != 2 or p[0] not in names or p[1] not in names | {NEAREST}]
        if bad:
            raise InputError("edges data", "relabel", f"(from, to) pairs of surface names expected, got {bad}; "
                             f"names: {', '.join(names)} (to: also {NEAREST})")
        if not 0.0 <= self.full_frame_frac <= 1.0:
            raise InputError("edges data", "full_frame_frac", f"must be in [0, 1], got {self.full_frame_frac}")

    @property
    def frames(self) -> int:
        return len(self.airports) * self.scale * sum(n for _, n in self.weather)


@dataclass(frozen=True)
class EdgeSample:
    """One training/evaluation pair. ``image``: ``(h, w, 3)`` uint8 RGB; ``segmentation``: ``(h, w)``
    int32 surface ids; ``box``: the frame box ``(x, y, w, h)`` cut out; ``scale``: crop px per frame px."""

    name: str
    image: np.ndarray
    segmentation: np.ndarray
    airport: str
    runway: str
    weather_class: str
    kind: str  # "roi" or "full"
    box: tuple[int, int, int, int]
    scale: float
    slant_distance_m: float

    def manifest(self) -> dict:
        return {
            "name": self.name, "airport": self.airport, "runway": self.runway, "weather": self.weather_class,
            "kind": self.kind, "shape": list(self.image.shape), "box": list(self.box), "scale": round(self.scale, 6),
            "slant_distance_m": round(self.slant_distance_m, 2),
            "image_sha256": hashlib.sha256(self.image.tobytes()).hexdigest(),
            "seg_sha256": hashlib.sha256(self.segmentation.tobytes()).hexdigest(),
        }


def runway_ends(icao: str) -> list[str]:
    """Open runway ends of ``icao`` long enough to land on (at least ``MIN_RUNWAY_M``), sorted."""
    recs = data.airport_runways(icao)
    if not recs:
        raise InputError("edges data", "airports",
                         f"unknown airport '{icao}' (not in the runway data {data.data_dir()})")
    ends = [e.ident for r in recs if not r.closed and (r.length_ft or 0) * data.FT >= MIN_RUNWAY_M
            for e in (r.low, r.high)]
    if not ends:
        raise InputError("edges data", "airports", f"{icao} has no open runway of {MIN_RUNWAY_M:.0f} m or more")
    return sorted(ends)


def segmentation_from_ids(ids: np.ndarray, merge_markings: bool = True,
                          relabel: tuple[tuple[str, str], ...] = ()) -> np.ndarray:
    """``(H, W)`` uint8 id buffer -> ``(H, W)`` int32 segmentation: light pixels take the nearest
    surface id; with ``merge_markings`` runway paint counts as runway; ``relabel`` (from, to)
    SurfaceId names merges classes (LIGHT kept as a class when relabelled to itself; to ``NEAREST``:
    the pixels take the nearest other surface, in the same fill as the lamps, before any other pair)."""
    keep_lights = ("LIGHT", "LIGHT") in relabel
    seg = ids.astype(np.int32)
    # a sprite's square keeps the surface id on some rows and writes 0 (a false SKY) or 255 on
    # others: sky rows with non-sky within 2 rows above and below, and every 255, are unknown
    nonsky = (ids != SurfaceId.SKY).astype(np.uint8)
    sandwiched = cv2.morphologyEx(nonsky, cv2.MORPH_CLOSE, np.ones((5, 1), np.uint8)) > 0
    unknown = (ids == LIGHT_ID) | ((ids == SurfaceId.SKY) & sandwiched)
    if not keep_lights:
        unknown |= ids == SurfaceId.LIGHT
    for src, dst in relabel:
        if dst == NEAREST:
            unknown |= ids == SurfaceId[src]
    if unknown.any() and not unknown.all():
        _, (ri, ci) = ndimage.distance_transform_edt(unknown, return_indices=True)
        seg = seg[ri, ci]
    if merge_markings:
        seg[seg == SurfaceId.MARKING] = SurfaceId.RUNWAY
    for src, dst in relabel:
        if dst != NEAREST:
            seg[seg == SurfaceId[src]] = SurfaceId[dst]
    return seg


def unlit(airport: Airport) -> Airport:
    """The same airport with its lamps out: no lamp sprites over the id buffer. (Not the runways'
    ``lighted``: that also chooses the airport's size class, hence its surroundings.)"""
    return replace(airport, lamps=False)


def cut(rgb: np.ndarray, seg: np.ndarray, box: tuple[int, int, int, int], long_px: int,
        max_upscale: float = 2.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Cut ``box`` out of an image and its segmentation and resize both like ``crop_roi`` does
    (image: area/linear, segmentation: nearest). Returns (image, segmentation, scale)."""
    x, y, w, h = box
    img, sg = rgb[y:y + h, x:x + w], seg[y:y + h, x:x + w]
    s = min(long_px / max(h, w), max_upscale)
    if abs(s - 1.0) <= 1e-6:
        return np.ascontiguousarray(img), np.ascontiguousarray(sg), 1.0
    img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    sg = cv2.resize(sg, None, fx=s, fy=s, interpolation=cv2.INTER_NEAREST)
    return np.ascontiguousarray(img), np.ascontiguousarray(sg, dtype=np.int32), float(s)


def roi_crop(rgb: np.ndarray, seg: np.ndarray, corners_px: np.ndarray, rng: np.random.Generator,
             cfg: EdgeDataConfig) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int, int], float] | None:
    """A jittered runway RoI crop through :func:`vision.edges.crop_roi`; None when too small."""
    h, w = rgb.shape[:2]
    lo, hi = corners_px.min(axis=0), corners_px.max(axis=0)
    poly = corners_px + rng.normal(0.0, cfg.corner_jitter_frac * float(max(hi - lo)), corners_px.shape)
    bbox = polygon_bbox(poly, w, h)
    if bbox is None:
        return None
    ecfg = EdgeConfig(work_size_px=cfg.work_size_px, margin_frac=float(rng.uniform(*cfg.margin_frac)))
    crop = crop_roi(rgb, Roi(poly, bbox), ecfg)
    if crop is None or min(crop.image.shape[:2]) < MIN_CROP_PX:
        return None
    # the frame box crop_roi cut (its own arithmetic)
    gx, gy = round(bbox[2] * ecfg.margin_frac), round(bbox[3] * ecfg.margin_frac)
    x0, y0 = max(0, bbox[0] - gx), max(0, bbox[1] - gy)
    x1, y1 = min(w, bbox[0] + bbox[2] + gx), min(h, bbox[1] + bbox[3] + gy)
    box = (x0, y0, x1 - x0, y1 - y0)
    sg = seg[y0:y1, x0:x1]
    if crop.scale != 1.0:
        sg = cv2.resize(sg, None, fx=crop.scale, fy=crop.scale, interpolation=cv2.INTER_NEAREST)
    if sg.shape != crop.image.shape[:2]:
        raise AssertionError(f"segmentation crop {sg.shape} != image crop {crop.image.shape[:2]}")
    return crop.image, np.ascontiguousarray(sg, dtype=np.int32), box, crop.scale


@dataclass(frozen=True)
class _Batch:
    icao: str
    runway: str
    weather_class: str
    count: int
    seed: np.random.SeedSequence


def _batches(cfg: EdgeDataConfig) -> list[_Batch]:
    """One batch per (airport, weather class), all seeded. Each airport is flown on up to
    ``runways_per_airport`` runway ends drawn for it, taken in turn."""
    root = np.random.SeedSequence(cfg.seed)
    out = []
    for icao, seq in zip(cfg.airports, root.spawn(len(cfg.airports)), strict=True):
        ends = runway_ends(icao)
        pick = np.random.default_rng(seq.spawn(1)[0]).permutation(len(ends))[:cfg.runways_per_airport]
        for j, ((wclass, n), bseq) in enumerate(zip(cfg.weather, seq.spawn(len(cfg.weather)), strict=True)):
            out.append(_Batch(icao, ends[int(pick[j % pick.size])], wclass, n * cfg.scale, bseq))
    return out


def iter_samples(cfg: EdgeDataConfig, renderer: Renderer,
                 progress: Callable[[int, int], None] | None = None) -> Iterator[EdgeSample]:
    """Render and cut every sample of ``cfg``, in a fixed order."""
    intr = CameraIntrinsics.from_fov(cfg.width_px, cfg.height_px, cfg.hfov_deg)
    airports: dict[tuple[str, str], Airport] = {}
    done, total = 0, cfg.frames
    for b in _batches(cfg):
        if b.count == 0:
            continue
        key = (b.icao, b.runway)
        if key not in airports:
            world = World(runway_from_ourairports(b.icao, b.runway, "edges data"))
            airports[key] = bridge.airport_for(world, cfg.scene_seed)
        airport = airports[key]
        plan_seed = int(b.seed.generate_state(2)[1])
        planned = plan(DatasetConfig(count=b.count, seed=plan_seed, cone=cfg.cone, weather=(b.weather_class,)),
                       airport, intr, CameraModel(mount="belly"), SceneWeather(), f"{b.icao}_{b.runway}")
        rng = np.random.default_rng(b.seed)
        for i, im in enumerate(planned):
            yield from _samples(cfg, renderer, airport, intr, im, rng, f"{b.icao}_{b.runway}_{b.weather_class}_{i:04d}")
            done += 1
            if progress is not None:
                progress(done, total)


def _samples(cfg: EdgeDataConfig, renderer: Renderer, airport: Airport, intr: CameraIntrinsics, im: PlannedImage,
             rng: np.random.Generator, name: str) -> list[EdgeSample]:
    """The RoI crop of one frame (unless too small), and with ``full_frame_frac`` the whole frame too."""
    noise = float(rng.uniform(*cfg.noise_sigma))
    full = bool(rng.random() < cfg.full_frame_frac)
    frame = renderer.draw(airport, im.pose, intr, im.weather, CameraModel(mount="belly", noise_sigma=noise),
                          seed=im.render_seed)
    ids = renderer.draw(unlit(airport), im.pose, intr, im.weather, CameraModel(mount="belly"), ids=True,
                        seed=im.render_seed).ids
    assert ids is not None
    seg = segmentation_from_ids(ids, cfg.merge_markings, cfg.relabel)
    out = []
    got = roi_crop(frame.rgb, seg, im.truth.corners_px, rng, cfg)
    if got is not None:
        img, sg, box, s = got
        out.append(EdgeSample(f"{name}_roi", img, sg, airport.icao, airport.runway.designator, im.weather_class,
                              "roi", box, s, float(im.truth.slant_distance_m)))
    if full:
        box = (0, 0, intr.width, intr.height)
        img, sg, s = cut(frame.rgb, seg, box, cfg.full_frame_px)
        out.append(EdgeSample(f"{name}_full", img, sg, airport.icao, airport.runway.designator, im.weather_class,
                              "full", box, s, float(im.truth.slant_distance_m)))
    return out


def generate(cfg: EdgeDataConfig, renderer: Renderer | None = None,
             progress: Callable[[int, int], None] | None = None) -> list[EdgeSample]:
    """All samples of ``cfg`` (see :func:`iter_samples`); a renderer is made when none is given."""
    own = renderer is None
    if renderer is None:  # one EGL context a process (sitl.bridges.renderer.shared_renderer)
        from sitl.bridges.renderer import shared_renderer

        renderer = shared_renderer()
    r = renderer
    try:
        return list(iter_samples(cfg, r, progress))
    finally:
        if own:
            r.close()


def config_dict(cfg: EdgeDataConfig) -> dict:
    """The config as plain JSON-able data."""
    d = asdict(cfg)
    d["weather"] = [list(w) for w in cfg.weather]
    return d


def eval_config(frames_per_class: int = 6, seed: int = 1000, **kw: object) -> EdgeDataConfig:
    """The held-out set: ``EVAL_AIRPORTS``, every weather class equally, RoI crops only."""
    weather = tuple((w, frames_per_class) for w in EDGE_WEATHER)
    base = EdgeDataConfig(airports=EVAL_AIRPORTS, weather=weather, seed=seed, full_frame_frac=0.0,
                          margin_frac=(0.12, 0.12), corner_jitter_frac=0.02)
    return replace(base, **kw)  # type: ignore[arg-type]


def held_out(train: EdgeDataConfig, test: EdgeDataConfig) -> bool:
    """No airport in both sets."""
    return not set(train.airports) & set(test.airports)

