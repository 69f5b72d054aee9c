"""LARD-style datasets: camera poses sampled in an approach cone, rendered with exact labels.

The layout is LARD's (deel-ai/LARD, ``data/infos.md``): ``DIR/images/*.png`` and ``DIR/DIR.csv``,
``;``-separated, one header line with LARD's columns, empty cells where a value is not known
(``time``: our images have no date). Labels come from ``scenes.lard.lard_row``: distances in
nautical miles, height in feet, LARD's attitude convention, corners A-D sorted by y then x.

Sampling (``ApproachCone``): the along-track distance is uniform, the lateral and vertical path
angles are uniform, and the camera attitude is drawn independently: yaw relative to the runway
heading, pitch below the horizon, roll. LARD removed images in which the runway was not whole
in the frame; we resample such poses instead (``require_whole_runway``), so every image is
labelled with four corners inside it.

Everything is validated and every pose and weather drawn before the first file is written; the
images and the CSV are staged in a sibling folder and moved into place at the end.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from scenes.geometry import camera_pose_from_aircraft
from scenes.lard import M_PER_NM, lard_row
from scenes.renderer import Renderer
from scenes.truth import RunwayTruth, runway_truth
from scenes.types import Airport, CameraIntrinsics, CameraModel, CameraPose, RunwayGeometry
from scenes.types import Weather as SceneWeather
from sitl.bridges import scenes as bridge
from sitl.config.scenario import Scenario
from sitl.errors import InputError
from sitl.output.atomic import staged_folder
from sitl.world.model import World

LARD_COLUMNS: tuple[str, ...] = (
    "image", "height", "width", "type", "original_dataset", "scenario", "airport", "runway",
    "time_to_landing", "weather", "night", "time", "slant_distance", "along_track_distance",
    "height_above_runway", "lateral_path_angle", "vertical_path_angle", "yaw", "pitch", "roll",
    "x_A", "y_A", "x_B", "y_B", "x_C", "y_C", "x_D", "y_D",
)
FORMATS = ("lard",)
MAX_TRIES_PER_IMAGE = 500


@dataclass(frozen=True)
class ApproachCone:
    """Where cameras are sampled, around the landing threshold. Ranges are (low, high).

    Defaults are LARD's generic approach cone; ``glideslope()`` widens the vertical path angle to
    the 4-10 degree approaches this project flies.
    """

    along_track_nm: tuple[float, float] = (0.08, 3.0)
    vertical_path_angle_deg: tuple[float, float] = (2.2, 3.8)
    lateral_path_angle_deg: tuple[float, float] = (-4.0, 4.0)
    yaw_deg: tuple[float, float] = (-10.0, 10.0)  # camera heading relative to the runway's
    pitch_deg: tuple[float, float] = (-8.0, 0.0)  # camera pitch, nose up positive
    roll_deg: tuple[float, float] = (-10.0, 10.0)  # right wing down positive

    def __post_init__(self) -> None:
        for name in ("along_track_nm", "vertical_path_angle_deg", "lateral_path_angle_deg", "yaw_deg",
                     "pitch_deg", "roll_deg"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} must be (low, high) with low <= high, got {(lo, hi)}")
        if self.along_track_nm[0] <= 0:
            raise ValueError(f"along_track_nm must be > 0 (before the threshold), got {self.along_track_nm}")
        if not (0 < self.vertical_path_angle_deg[0] and self.vertical_path_angle_deg[1] < 45):
            raise ValueError(f"vertical_path_angle_deg must lie in (0, 45), got {self.vertical_path_angle_deg}")
        if not (-45 < self.lateral_path_angle_deg[0] and self.lateral_path_angle_deg[1] < 45):
            raise ValueError(f"lateral_path_angle_deg must lie in (-45, 45), got {self.lateral_path_angle_deg}")

    @classmethod
    def lard(cls) -> ApproachCone:
        return cls()

    @classmethod
    def glideslope(cls) -> ApproachCone:
        """Steep approaches: 4-10 degree path angles, out to 2 NM (1 NM at 10 degrees is 330 m up)."""
        return cls(along_track_nm=(0.08, 2.0), vertical_path_angle_deg=(4.0, 10.0))


CONES: dict[str, Callable[[], ApproachCone]] = {"lard": ApproachCone.lard, "glideslope": ApproachCone.glideslope}


@dataclass(frozen=True)
class ConeSample:
    """One sampled camera: its place in the runway frame and its attitude (degrees)."""

    along_track_m: float  # before the threshold, > 0
    cross_track_m: float  # right of the centreline
    height_m: float
    heading_deg: float
    pitch_deg: float
    roll_deg: float


def sample_cone(cone: ApproachCone, runway: RunwayGeometry, rng: np.random.Generator) -> ConeSample:
    """One uniform draw from the cone (no visibility check)."""
    along = rng.uniform(*cone.along_track_nm) * M_PER_NM
    lateral = math.radians(rng.uniform(*cone.lateral_path_angle_deg))
    vertical = math.radians(rng.uniform(*cone.vertical_path_angle_deg))
    return ConeSample(
        along_track_m=along,
        cross_track_m=along * math.tan(lateral),
        height_m=along * math.tan(vertical),
        heading_deg=(runway.heading_deg + rng.uniform(*cone.yaw_deg)) % 360.0,
        pitch_deg=rng.uniform(*cone.pitch_deg),
        roll_deg=rng.uniform(*cone.roll_deg),
    )


def sample_pose(sample: ConeSample, runway: RunwayGeometry) -> CameraPose:
    """The camera of a cone sample, in the airport's (flat) ENU frame."""
    pos = runway.to_enu(np.array(-sample.along_track_m), np.array(sample.cross_track_m))
    pos = pos + np.array([0.0, 0.0, sample.height_m])
    return camera_pose_from_aircraft(pos, sample.heading_deg, sample.pitch_deg, sample.roll_deg)


def whole_runway_in_view(truth: RunwayTruth, intr: CameraIntrinsics) -> bool:
    """All four threshold-to-threshold corners in front of the camera and inside the image."""
    c = truth.corners_px
    return bool(
        truth.corners_in_front
        and np.all(np.isfinite(c))
        and np.all((c[:, 0] >= 0) & (c[:, 0] <= intr.width - 1) & (c[:, 1] >= 0) & (c[:, 1] <= intr.height - 1))
    )


# Weather classes: a name, and how to draw one weather of that class from the scenario's.
def _clear(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(base, visibility_m=rng.uniform(20_000, 60_000), rain=0.0, snow=0.0, snow_cover=0.0,
                   overcast=rng.uniform(0.0, 0.3), night=False, sun_elevation_deg=rng.uniform(15, 65),
                   sun_azimuth_deg=rng.uniform(0, 360))


def _overcast(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(_clear(base, rng), overcast=rng.uniform(0.7, 1.0), visibility_m=rng.uniform(8_000, 25_000))


def _fog(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(_clear(base, rng), overcast=rng.uniform(0.5, 1.0), visibility_m=rng.uniform(1_500, 5_000))


def _rain(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(_clear(base, rng), rain=rng.uniform(0.3, 0.9), overcast=rng.uniform(0.7, 1.0),
                   visibility_m=rng.uniform(3_000, 10_000))


def _snow(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(_clear(base, rng), snow=rng.uniform(0.2, 0.8), snow_cover=rng.uniform(0.3, 0.9),
                   overcast=rng.uniform(0.7, 1.0), visibility_m=rng.uniform(2_500, 8_000))


def _dusk(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(_clear(base, rng), sun_elevation_deg=rng.uniform(0.5, 8.0))


def _night(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return replace(_clear(base, rng), night=True, sun_elevation_deg=-30.0, visibility_m=rng.uniform(8_000, 30_000))


def _as_given(base: SceneWeather, rng: np.random.Generator) -> SceneWeather:
    return base


WEATHER_CLASSES: dict[str, Callable[[SceneWeather, np.random.Generator], SceneWeather]] = {
    "scenario": _as_given, "clear": _clear, "overcast": _overcast, "fog": _fog, "rain": _rain,
    "snow": _snow, "dusk": _dusk, "night": _night,
}


def weather_label(name: str, weather: SceneWeather) -> str:
    """LARD's weather column: empty for clear air, else what is falling or hanging in it."""
    if name != "scenario":
        return "" if name == "clear" else name
    if weather.rain > 0:
        return "rain"
    if weather.snow > 0:
        return "snow"
    return "fog" if weather.visibility_m < 5_000 else ""


@dataclass(frozen=True)
class DatasetConfig:
    """What to generate. ``weather`` lists the classes drawn from, uniformly per image."""

    count: int
    seed: int = 0
    cone: ApproachCone = ApproachCone()
    weather: tuple[str, ...] = ("scenario",)
    require_whole_runway: bool = True
    # Fog, rain and snow never hide the runway completely: the visibility is raised until the
    # threshold keeps this share of its contrast (Koschmieder), or a label would mark a runway
    # no one could see. 0 turns the floor off.
    min_contrast: float = 0.05
    airframe: bool = False  # draw the nose of a nose mount (LARD's images show no airframe)
    format: str = "lard"


@dataclass(frozen=True)
class PlannedImage:
    """One image, fully decided before anything is rendered."""

    name: str
    sample: ConeSample
    pose: CameraPose
    truth: RunwayTruth
    weather_class: str
    weather: SceneWeather
    render_seed: int


def validate(config: DatasetConfig, source: str = "dataset") -> None:
    """Bad settings as InputError, before any work."""
    if config.format not in FORMATS:
        raise InputError(source, "--format", f"unknown format '{config.format}'; available: {', '.join(FORMATS)}")
    if not 1 <= config.count <= 1_000_000:
        raise InputError(source, "--count", f"must be between 1 and 1000000 (got {config.count})")
    if not 0 <= config.min_contrast < 1:
        raise InputError(source, "--min-contrast", f"must be in [0, 1) (got {config.min_contrast})")
    if not 0 <= config.seed < 2**63:
        raise InputError(source, "--seed", f"must be a non-negative integer (got {config.seed})")
    unknown = [w for w in config.weather if w not in WEATHER_CLASSES]
    if unknown or not config.weather:
        raise InputError(source, "--weather", f"unknown weather class '{','.join(unknown)}'; "
                         f"available: {', '.join(WEATHER_CLASSES)}")


def plan(
    config: DatasetConfig,
    airport: Airport,
    intr: CameraIntrinsics,
    model: CameraModel,
    base_weather: SceneWeather,
    stem: str,
) -> list[PlannedImage]:
    """Draw every pose and weather (seeded) and compute the labels; nothing is rendered."""
    rng = np.random.default_rng(config.seed)
    rwy = airport.runway
    out: list[PlannedImage] = []
    for i in range(config.count):
        wclass = config.weather[int(rng.integers(len(config.weather)))]
        weather = replace(WEATHER_CLASSES[wclass](base_weather, rng), seed=int(rng.integers(2**31)))
        for _ in range(MAX_TRIES_PER_IMAGE):
            sample = sample_cone(config.cone, rwy, rng)
            pose = sample_pose(sample, rwy)
            truth = runway_truth(rwy, pose, intr, model, terrain=airport.terrain)
            if not config.require_whole_runway or whole_runway_in_view(truth, intr):
                break
        else:
            raise InputError(
                "dataset", "cone",
                f"no pose among {MAX_TRIES_PER_IMAGE} draws shows the whole runway with this camera "
                f"({intr.width}x{intr.height} px, {intr.hfov_deg:.1f} deg); widen camera.hfov_deg or narrow the cone",
            )
        if config.min_contrast > 0:
            floor = 3.912 * truth.slant_distance_m / -math.log(config.min_contrast)
            weather = replace(weather, visibility_m=max(weather.visibility_m, floor))
        out.append(PlannedImage(f"images/{stem}_{i:06d}.png", sample, pose, truth, wclass, weather,
                                int(rng.integers(2**31))))
    return out


def _cell(value: object) -> str:
    """CSV text of one value; the same value always gives the same text."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float | np.floating):
        return repr(round(float(value), 4))
    return str(value)


def lard_csv(rows: list[dict[str, object]]) -> str:
    """LARD's CSV text: ``;``-separated, the header line, then one line per image."""
    buf = io.StringIO()
    writer = csv.writer(buf, delimiter=";", lineterminator="\n")
    writer.writerow(LARD_COLUMNS)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in LARD_COLUMNS])
    return buf.getvalue()


@dataclass(frozen=True)
class DatasetResult:
    out_dir: Path
    csv_path: Path
    images: int


def generate(
    world: World,
    scenario: Scenario,
    config: DatasetConfig,
    out_dir: Path,
    renderer: Renderer | None = None,
    *,
    overwrite: bool = False,
    source: str | Path | None = None,
) -> DatasetResult:
    """Generate a dataset into ``out_dir`` (``DIR/images/*.png`` and ``DIR/DIR.csv``), atomically.
    ``source``: the scenario file, beside which the scene's files (assets, terrain, imagery) are found.

    Raises InputError before writing anything when the settings, the output folder or the cone
    are unusable. ``renderer``: reuse one (a new EGL context is made otherwise).
    """
    validate(config)
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and not overwrite)):
        raise InputError(str(out_dir), "--out", "exists and is not an empty folder (pass --overwrite to replace it)")
    rw = world.runway
    airport = bridge.airport_for(world, scenario.seed, scenario.weather.runway_surface,
                                 scene=scenario.scene, source=source)
    intr = bridge.intrinsics_for(scenario.camera)
    model = bridge.camera_model_for(scenario.camera)
    if not config.airframe:
        model = replace(model, mount="belly")  # the mount only decides whether the nose is drawn
    base = bridge.weather_for(scenario.weather, scenario.seed)
    stem = f"{rw.airport}_{rw.designator}"
    images = plan(config, airport, intr, model, base, stem)
    speed = scenario.approach.approach_speed_m_s
    aim = scenario.approach.aim_point_m

    if renderer is None:  # one EGL context a process, shared (and so never closed here)
        from sitl.bridges.renderer import shared_renderer

        renderer = shared_renderer()
    with staged_folder(out_dir) as staging:  # a reader sees the old folder or the whole new one
        (staging / "images").mkdir()
        rows = []
        for im in images:
            frame = renderer.draw(airport, im.pose, intr, im.weather, model, seed=im.render_seed)
            ok, png = cv2.imencode(".png", np.ascontiguousarray(frame.rgb[..., ::-1]))
            if not ok:
                raise OSError(f"could not encode {im.name}")
            (staging / im.name).write_bytes(png.tobytes())
            row = lard_row(im.name, rw.airport, rw.designator, im.pose, intr, im.truth,
                           time_to_landing_s=round((im.sample.along_track_m + aim) / speed, 2))
            row.update(
                scenario=f"{stem}_{config.count}",  # LARD: AIRPORT_RUNWAY_NBIMAGES, one "approach"
                weather=weather_label(im.weather_class, im.weather),
                night=im.weather.is_dark,
                time=None,
                **{k: round(float(row[k]), 3) for k in ("x_A", "y_A", "x_B", "y_B", "x_C", "y_C", "x_D", "y_D")},
            )
            rows.append(row)
        csv_name = f"{out_dir.name}.csv"
        (staging / csv_name).write_text(lard_csv(rows), encoding="utf-8")
    return DatasetResult(out_dir, out_dir / csv_name, len(images))
