"""Scenario files: a YAML document validated against a schema with defaults.

YAML only overrides defaults; unknown keys, wrong types and out-of-range values are errors naming
the file, the field path and what is allowed. A loaded scenario is immutable (frozen models).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StrictInt, ValidationError, model_validator

from sitl.config import paths
from sitl.config.defaults import BANK_FAR_M, BANK_NEAR_M
from sitl.config.overrides import apply_overrides
from sitl.config.yamlio import load_yaml
from sitl.errors import InputError

SCENARIO_DIR = paths.scenarios_dir()
FISHEYE_MAX_OFF_AXIS_DEG = 80.0  # as scenes.camera draws a fisheye on its pinhole canvas


class _Model(BaseModel):
    # No NaN or infinity anywhere: every number of a scenario is finite, and bounded below.
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)


class RunwayGeometry(_Model):
    """An explicit runway, for fields not in the data."""

    name: str = "CUSTOM"
    designator: str = "09"
    threshold_lat_deg: float = Field(ge=-90, le=90)
    threshold_lon_deg: float = Field(ge=-180, le=180)
    elevation_m: float = Field(default=0.0, ge=-500.0, le=9000.0, description="threshold elevation, MSL")
    heading_deg: float = Field(ge=0, lt=360)
    length_m: float = Field(default=1500.0, gt=100, le=6000)
    width_m: float = Field(default=30.0, ge=10, le=100)
    displaced_threshold_m: float = Field(default=0.0, ge=0, le=5000.0)

    @model_validator(mode="after")
    def _threshold_on_the_runway(self) -> RunwayGeometry:
        if self.displaced_threshold_m >= self.length_m - 100.0:
            raise ValueError(f"displaced_threshold_m ({self.displaced_threshold_m:g}) must leave at least 100 m of the "
                             f"{self.length_m:g} m runway to land on")
        return self


class MapOffset(_Model):
    """Where the autopilot believes the runway is, relative to where it is (GNSS/map error)."""

    lateral_m: float = Field(default=0.0, ge=-500, le=500, description="positive: believed right")
    longitudinal_m: float = Field(default=0.0, ge=-2000, le=2000, description="positive: believed further")


class Approach(_Model):
    glideslope_deg: float = Field(default=6.0, ge=2.5, le=12.0, description="3: conventional; 4-10: the design sweep")
    glide_path: Literal["mission", "scenario"] = Field(
        default="scenario", description="mission: the leg into NAV_LAND sets the slope (ArduPlane); scenario: "
        "glideslope_deg")
    start_distance_m: float = Field(default=3000.0, ge=500.0, le=20000.0, description="from the threshold")
    aim_point_m: float = Field(default=100.0, ge=0.0, le=1000.0, description="glide path meets runway")
    approach_speed_m_s: float = Field(default=22.0, ge=18.0, le=35.0)
    decision_height_m: float = Field(default=30.0, ge=5.0, le=300.0)
    flare_height_m: float | None = Field(default=None, ge=1.0, le=30.0, description="None: from sink rate")
    map_offset: MapOffset = MapOffset()
    go_around_at_height_m: float | None = Field(
        default=None, ge=1.0, le=1000.0, description="command a go-around at this height (scripted)"
    )
    missed_approach_height_m: float = Field(default=120.0, ge=30.0, le=1000.0)


class Wind(_Model):
    speed_kt: float = Field(default=0.0, ge=0.0, le=40.0)
    from_deg: float = Field(default=0.0, ge=0.0, le=360.0, description="true direction it blows from")
    crosswind_kt: float | None = Field(
        default=None, ge=-40.0, le=40.0, description="shorthand: wind at 90 deg to the runway (+ from the right)"
    )
    gust_kt: float = Field(default=0.0, ge=0.0, le=30.0, description="peak gust above the steady wind")
    turbulence: Literal["none", "light", "moderate", "severe"] = "none"

    @model_validator(mode="after")
    def _one_way(self) -> Wind:
        if self.crosswind_kt is not None and self.speed_kt != 0.0:
            raise ValueError("give either speed_kt/from_deg or crosswind_kt, not both")
        return self


class Aircraft(_Model):
    model: Literal["ultra"] = "ultra"


class Camera(_Model):
    mount: Literal["nose", "belly"] = "nose"
    pitch_deg: float = Field(default=-8.0, ge=-90.0, le=30.0, description="below the body x axis: negative")
    offset_m: tuple[Annotated[float, Field(ge=-20.0, le=20.0)], Annotated[float, Field(ge=-20.0, le=20.0)],
                    Annotated[float, Field(ge=-20.0, le=20.0)]] = (1.5, 0.0, 0.0)
    width_px: int = Field(default=1280, ge=64, le=4096)
    height_px: int = Field(default=720, ge=48, le=4096)
    hfov_deg: float = Field(default=60.0, gt=5.0, lt=180.0, description="below 150 but for a fisheye")
    fps: float = Field(default=30.0, gt=0.0, le=120.0)
    lens: Literal["pinhole", "brown", "fisheye"] | None = Field(
        default=None, description="None: brown when any of k1 k2 p1 p2 k3 is set, else pinhole")
    k1: float = Field(default=0.0, ge=-1.0, le=1.0, description="radial distortion, as OpenCV's k1 (brown or fisheye)")
    k2: float = Field(default=0.0, ge=-1.0, le=1.0)
    p1: float = Field(default=0.0, ge=-0.1, le=0.1, description="tangential distortion (brown only)")
    p2: float = Field(default=0.0, ge=-0.1, le=0.1)
    k3: float = Field(default=0.0, ge=-1.0, le=1.0)
    k4: float = Field(default=0.0, ge=-1.0, le=1.0, description="fisheye only (Kannala-Brandt k1..k4, cv2.fisheye)")
    sensor: Literal["colour", "grey"] = "colour"
    supersample: int = Field(default=1, ge=1, le=4, description="draw the scene this many times finer than the "
                             "sensor's width_px x height_px and average it down (a low-resolution sensor integrates "
                             "its pixels), e.g. 320x240 with supersample 3")
    compression: str = Field(default="none", description="none | jpeg:Q (1..100) | h264:KBPS (100..100000)")
    windscreen: bool = Field(default=False, description="behind the cockpit glass: reflection, rain on it")
    wiper: bool = Field(default=False, description="a wiper sweeping the windscreen (needs windscreen)")
    noise_sigma: float = Field(default=0.0, ge=0.0, le=50.0)
    motion_blur: bool = False
    enabled: bool = False
    msaa: Literal[0, 2, 4] = Field(default=0, description="multisample anti-aliasing samples (0: off)")
    nose_top_deg: float = Field(
        default=3.5, ge=0.0, le=45.0, description="nose mount: the nose's top edge below the optical axis"
    )

    @model_validator(mode="after")
    def _lens_and_sensor(self) -> Camera:
        lens = self.lens or ("brown" if any((self.k1, self.k2, self.p1, self.p2, self.k3)) else "pinhole")
        if lens != "fisheye" and self.hfov_deg >= 150.0:
            raise ValueError(f"hfov_deg must be < 150 for a {lens} lens (a fisheye goes to 180), got {self.hfov_deg:g}")
        if self.lens is None and self.k4:
            raise ValueError("k4 is a fisheye coefficient: set lens: fisheye, or use k1 k2 p1 p2 k3")
        if lens == "pinhole" and any((self.k1, self.k2, self.p1, self.p2, self.k3, self.k4)):
            raise ValueError("lens pinhole takes no distortion coefficients (k1 k2 p1 p2 k3 k4 must be 0)")
        if lens == "brown" and self.k4:
            raise ValueError("k4 is a fisheye coefficient: set lens: fisheye, or use k1 k2 p1 p2 k3")
        if lens == "fisheye":
            if self.p1 or self.p2:
                raise ValueError("lens fisheye has no tangential terms: p1 and p2 must be 0")
            w, h = self.width_px, self.height_px
            ks = (self.k1, self.k2, self.k3, self.k4)

            def theta_d(t: float) -> float:
                t2 = t * t
                return t * (1 + t2 * (ks[0] + t2 * (ks[1] + t2 * (ks[2] + t2 * ks[3]))))

            half = math.radians(self.hfov_deg) / 2
            if theta_d(half) <= 0:
                raise ValueError(f"the fisheye coefficients fold the field back before hfov_deg {self.hfov_deg:g}")
            corner = math.hypot(w / 2, h / 2) / ((w / 2) / theta_d(half))  # normalised radius of a corner
            if corner > theta_d(math.radians(FISHEYE_MAX_OFF_AXIS_DEG)):
                raise ValueError(
                    f"fisheye hfov_deg {self.hfov_deg:g} puts the image corners more than {FISHEYE_MAX_OFF_AXIS_DEG:g} "
                    "deg off the axis, wider than the renderer draws: lower hfov_deg")
        if self.width_px * self.supersample > 4096 or self.height_px * self.supersample > 4096:
            raise ValueError(f"supersample {self.supersample} draws {self.width_px * self.supersample}x"
                             f"{self.height_px * self.supersample}: at most 4096 px a side")
        kind, _, value = self.compression.partition(":")
        ok = self.compression == "none" or (
            kind == "jpeg" and value.isdigit() and 1 <= int(value) <= 100
        ) or (kind == "h264" and value.replace(".", "", 1).isdigit() and 100 <= float(value) <= 100000)
        if not ok:
            raise ValueError(f"compression must be none, jpeg:Q (Q 1..100) or h264:KBPS (KBPS 100..100000), "
                             f"got {self.compression!r}")
        if self.wiper and not self.windscreen:
            raise ValueError("wiper needs windscreen: true")
        return self


class Weather(_Model):
    visibility_m: float = Field(default=20000.0, ge=10.0, le=100000.0)
    rain: float = Field(default=0.0, ge=0.0, le=1.0)
    snow: float = Field(default=0.0, ge=0.0, le=1.0)
    overcast: float = Field(default=0.0, ge=0.0, le=1.0)
    sun_elevation_deg: float = Field(default=45.0, ge=-90.0, le=90.0)
    sun_azimuth_deg: float = Field(default=180.0, ge=0.0, le=360.0)
    night: bool = False
    turbidity: float | None = Field(
        default=None, ge=1.7, le=10.0, description="Preetham's physical sky at this turbidity (2 very clear, "
        "3 clear, 6 hazy); None: the gradient sky")
    clouds: Literal["none", "broken", "overcast", "cumulus"] = Field(
        default="none", description="a seeded cloud layer in the sky, its shadows on the ground")
    cloud_base_m: float | None = Field(default=None, ge=50.0, le=12000.0,
                                       description="cloud base above the threshold; None: the kind's typical base")
    runway_surface: Literal["auto", "asphalt", "concrete", "worn", "grass-edge", "wet", "snow-edges"] = "auto"
    snow_cover: float | None = Field(
        default=None, ge=0.0, le=1.0, description="snow lying on the ground; None: 0.6 with snow-edges, else 0"
    )


class VisionDecision(_Model):
    """When the vision module says LAND at the decision height (else ABORT: go around)."""

    window_frames: int = Field(default=15, ge=1, le=300)
    min_found_fraction: float = Field(default=0.8, ge=0.0, le=1.0)
    min_confidence: float = Field(default=0.6, ge=0.0, le=1.0)
    max_lateral_offset_m: float = Field(default=5.0, ge=0.0, le=100.0)
    max_heading_error_deg: float = Field(default=5.0, ge=0.0, le=45.0)


class Vision(_Model):
    """The onboard vision module in the loop (needs the camera)."""

    enabled: bool = False
    detector: Literal["surf", "sift", "orb"] = "surf"
    edges: Literal["sf", "canny"] = "canny"
    sf_trees: int = Field(default=2, ge=1, le=8, description="Structured Forests trees evaluated per location")
    # a speed option that costs accuracy, so off (2.0, EdgeConfig's) by default: on the 1280x720
    # tracking frames of bench/track_profile.py (runway ~55 px wide at 900 m, its crop enlarged 2x)
    # Structured Forests at 1.5 cost ~5.5 ms instead of ~8.3 (CPU clock, one core) and the offset
    # error went from 0.09 to 0.12 m on average; at 1.0, ~3 ms and 0.28 m
    edge_max_upscale: float = Field(
        default=2.0, ge=1.0, le=4.0, description="a small (distant) runway's RoI crop is enlarged at most this "
        "much before its edges are found (EdgeConfig.max_upscale): lower is faster (the edge stage's cost "
        "grows with the crop's area) and less precise on distant runways")
    sf_model: str | None = Field(
        default=None, min_length=1, description="Structured Forests model file (.yml.gz, as runway-sitl "
        "train-edges writes one), absolute or relative to the scenario file; default: the shipped model")
    sf_blur_sigma: float = Field(
        default=0.0, ge=0.0, le=5.0, description="Gaussian blur (sigma, crop px) before Structured Forests: "
        "for noisy cameras (the shipped forest was trained on clean renders; realistic-camera F1 0.67 -> 0.78 "
        "at 1.6 with the RoI given, clear 0.925 -> 0.914); 0 off")
    sf_noise_gate: float = Field(
        default=2.0, ge=0.0, le=50.0, description="Structured Forests' noise-adaptive blur (used when "
        "sf_blur_sigma is 0): a RoI crop whose pixels carry more estimated sensor noise than this (grey levels) "
        "is blurred until ~0.8 remains (EdgeConfig.sf_noise_gate; rendered frames without camera.noise_sigma "
        "estimate <= 1.3); 0 off")
    sf_snap_px: int = Field(
        default=3, ge=0, le=8, description="in RoI crops stretched for low contrast or blurred for sensor noise, "
        "Structured Forests' edges moved onto Canny's where one lies within this many crop px, the forest's own kept "
        "where none does (EdgeConfig.sf_snap_px: the forest finds the runway's edges, the gradient places them); "
        "0: the forest's own edges, as in the paper")
    roi_source: Literal["detect", "truth"] = Field(
        default="detect", description="detect: SURF + homography + CSRT (the pipeline); truth: the runway "
        "polygon from the ground truth each frame, to evaluate the edge, Hough and Kalman stages alone")
    references: int = Field(default=12, ge=1, le=30, description="reference images in the bank")
    # The bank's views run from bank_far_m to bank_near_m before the threshold. Nearer references
    # help when the approach is crabbed close in: a frame yawed 13 deg at 250 m matched the 400 m
    # reference on 7-11 inliers in 1.2 km fog and 10 kt crosswind, a 150 m one on 53-79.
    bank_near_m: float = Field(default=BANK_NEAR_M, ge=50.0, le=19_999.0,
                               description="the nearest reference view, metres before the threshold")
    bank_far_m: float = Field(default=BANK_FAR_M, ge=51.0, le=20_000.0,
                              description="the farthest reference view, metres before the threshold")
    contrast: Literal["none", "clahe"] = Field(
        default="none", description="contrast normalisation of the grey image before feature detection, in the "
        "bank and in every frame (clahe: for fog and night)")
    lights: bool = Field(default=False, description="when no reference matches, find the runway from its "
                         "edge-light rows (dark frames only)")
    keyframes: bool = Field(default=False, description="when no reference matches, match the frame of the last "
                            "accepted re-detection (a keyframe) instead (vision.roi)")
    bank_conditions: tuple[Literal["clear", "fog", "night", "rain", "scenario"], ...] = Field(
        default=("clear",), min_length=1, max_length=5,
        description="the weathers the references are rendered in (each view once per condition); scenario: "
        "the scenario's own weather")
    redetect_every: int = Field(default=10, ge=1, le=1000, description="frames between feature re-detections")
    # false by default in the loop: on a 120 deg fisheye (default and cl-crosswind-15kt scenarios) the
    # undistorted fit is ahead overall (89.6 / 72.9 % against 87.9 / 72.8 %) and at the crosswind's
    # decision, but not in every band (beyond 1 km in the crosswind: 67 against 79 %), and a default of
    # true would change paper-tables' realistic-camera class (k1 -0.12); see the README's scenario keys
    undistort_edges: bool = Field(
        default=False, description="with a distorted lens (camera.lens brown or fisheye, or k1/k2), undistort the "
        "RoI's edge points before fitting lines, which are then reported and scored in the undistorted image; "
        "false fits straight lines to the curved sidelines of the camera's own image (no effect on a pinhole lens)")
    redetect_after_decision_every: int = Field(
        default=10, ge=1, le=1000, description="after the land/abort decision, a lost runway is re-detected "
        "on every this many frames only (1: every frame)")
    start_distance_m: float = Field(default=2500.0, ge=100.0, le=20000.0,
                                    description="camera and vision run once this close to the threshold")
    decision: VisionDecision = VisionDecision()

    @model_validator(mode="after")
    def _distinct_conditions(self) -> Vision:
        if len(set(self.bank_conditions)) != len(self.bank_conditions):
            raise ValueError(f"bank_conditions lists a condition twice: {list(self.bank_conditions)}")
        if not self.bank_near_m < self.bank_far_m:
            raise ValueError(f"bank_near_m ({self.bank_near_m}) must be less than bank_far_m ({self.bank_far_m})")
        return self


class SceneAsset(_Model):
    """A mesh file (OBJ, glTF, GLB) standing in the scene, placed in the runway frame."""

    path: str = Field(min_length=1, description="absolute, or relative to the scenario file")
    along_m: float = Field(default=0.0, ge=-30000.0, le=30000.0, description="from the threshold, landing direction")
    cross_m: float = Field(default=0.0, ge=-30000.0, le=30000.0, description="right of the centreline: positive")
    height_m: float = Field(default=0.0, ge=-100.0, le=1000.0, description="the model's origin above the runway")
    heading_deg: float = Field(default=0.0, ge=-360.0, le=360.0,
                               description="the model's north, clockwise from the landing direction")
    scale: float = Field(default=1.0, gt=0.0, le=1000.0)
    up_axis: Literal["y", "z"] = Field(default="y", description="y: glTF/OBJ convention; z: already z-up")
    surface: Literal["building", "tree"] = Field(default="building", description="its id in the id image")
    colour_rgb: tuple[float, float, float] | None = Field(
        default=None, description="linear albedo 0..1 overriding the file's colours"
    )

    @model_validator(mode="after")
    def _colour_range(self) -> SceneAsset:
        if self.colour_rgb is not None and not all(0.0 <= c <= 1.0 for c in self.colour_rgb):
            raise ValueError(f"colour_rgb values must be in [0, 1], got {list(self.colour_rgb)}")
        return self


def _yaml_on_off(value: Any) -> Any:
    """YAML 1.1 reads a bare ``on`` / ``off`` (in a file or ``--set scene.water=on``) as a boolean:
    take True as "on" and False as "off" for the auto/on/off switches."""
    if value is True:
        return "on"
    if value is False:
        return "off"
    return value


AutoOnOff = Annotated[Literal["auto", "on", "off"], BeforeValidator(_yaml_on_off)]


class Relief(_Model):
    """A made-up relief (seeded fractal noise) when there is no elevation model; 0: none."""

    amplitude_m: float = Field(default=0.0, ge=0.0, le=3000.0, description="highest point above the threshold")
    seed: StrictInt = Field(default=0, ge=0, lt=2**31)


class Scene(_Model):
    """What the renderer draws besides the runways and the procedural surroundings, and the ground
    the aircraft flies over (sitl/world/terrain.py)."""

    assets: tuple[SceneAsset, ...] = Field(default=(), max_length=64)
    runway_class: Literal["auto", "non-instrument", "non-precision", "precision"] = Field(
        default="auto",
        description="the landing runway's Annex 14 class, which decides its marks (aiming point, touchdown "
        "zone, side stripes); auto: inferred from the runway data (scenes.runway_class)",
    )
    approach_lights: Literal["auto", "none", "simple", "cat1", "cat2"] = Field(
        default="auto",
        description="the landing runway's approach lighting system; auto: from its length, width and "
        "lighting (scenes.lights.approach_type)",
    )
    shoulders: AutoOnOff = Field(
        default="auto", description="paved shoulders on runways 45-60 m wide; auto: at large airports"
    )
    elevation: str | None = Field(default=None, min_length=1,
                                  description="elevation model: 1-band GeoTIFF (m MSL, any CRS), relative to the "
                                  "scenario file")
    imagery: str | None = Field(default=None, min_length=1,
                                description="orthophoto: RGB or RGBA GeoTIFF (any CRS), relative to the scenario file")
    runways_over_imagery: bool = Field(
        default=False, description="draw the runways (pavement and paint) over the orthophoto; false: the photo "
        "shows its own runways (their ids in the truth still come from the runway data)")
    relief: Relief = Relief()
    water: AutoOnOff = Field(
        default="auto", description="the sea from GSHHG: auto on any terrain grid and, at an airport of the data "
        "with the sea within 12 km (sitl.world.coast), on flat ground; on also on flat ground anywhere; off never")
    terrain_radius_m: float = Field(default=12000.0, ge=1000.0, le=40000.0,
                                    description="the terrain grid reaches this far from the threshold")

    @model_validator(mode="after")
    def _one_source(self) -> Scene:
        if self.elevation is not None and self.relief.amplitude_m > 0:
            raise ValueError("give scene.elevation or scene.relief, not both (the relief is for fields without a "
                             "survey)")
        return self


class Limits(_Model):
    max_sim_time_s: float = Field(default=600.0, gt=0.0, le=7200.0)


class TouchdownBox(_Model):
    """Where touchdown must happen, in the runway frame. None: the touchdown zone, half-width/2."""

    along_min_m: float | None = Field(default=None, ge=-1000.0, le=6000.0)
    along_max_m: float | None = Field(default=None, ge=-1000.0, le=6000.0)
    cross_max_m: float | None = Field(default=None, ge=0.0, le=500.0)

    @model_validator(mode="after")
    def _ordered(self) -> TouchdownBox:
        if self.along_min_m is not None and self.along_max_m is not None and self.along_min_m > self.along_max_m:
            raise ValueError(f"along_min_m ({self.along_min_m:g}) is past along_max_m ({self.along_max_m:g})")
        return self


class Expect(_Model):
    outcome: Literal[
        "landed", "go-around", "runway-excursion", "undershoot", "hard-landing", "crash", "timeout", "any"
    ] | None = None
    touchdown: TouchdownBox | None = None
    max_sink_rate_m_s: float | None = Field(default=None, gt=0.0, le=20.0)
    max_glideslope_error_deg_rms: float | None = Field(default=None, gt=0.0, le=45.0)
    decision: Literal["land", "abort"] | None = Field(default=None, description="the vision module's decision")
    min_terrain_clearance_m: float | None = Field(
        default=None, ge=0.0, le=3000.0, description="lowest height above the terrain over 1 km from the runways")


class Scenario(_Model):
    name: str = "unnamed"
    description: str = ""
    seed: StrictInt = Field(default=0, ge=0, lt=2**31)
    airport: str | None = Field(default=None, min_length=3, max_length=8)
    runway: str | None = None
    runway_geometry: RunwayGeometry | None = None
    mission: str | None = Field(default=None, description="QGC WPL 110 file to fly instead of the approach")
    aircraft: Aircraft = Aircraft()
    approach: Approach = Approach()
    wind: Wind = Wind()
    camera: Camera = Camera()
    weather: Weather = Weather()
    vision: Vision = Vision()
    scene: Scene = Scene()
    limits: Limits = Limits()
    expect: Expect = Expect()
    record_hz: float = Field(default=10.0, gt=0.0, le=120.0)

    @model_validator(mode="after")
    def _runway_given_once(self) -> Scenario:
        if self.runway_geometry is not None and (self.airport or self.runway):
            raise ValueError("give airport+runway or runway_geometry, not both")
        if (self.airport is None) != (self.runway is None):
            raise ValueError("airport and runway go together")
        if self.runway_geometry is None and self.airport is None and self.mission is None:
            raise ValueError("name a runway: airport+runway, runway_geometry, or a mission to derive it from")
        return self


def _describe(err: dict[str, Any]) -> tuple[str, str]:
    loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
    msg = err["msg"]
    ctx = err.get("ctx") or {}
    kind = err["type"]
    if kind == "extra_forbidden":
        return loc, "unknown key"
    if kind == "literal_error" and "expected" in ctx:
        msg = f"expected one of {ctx['expected']}"
    elif kind in ("greater_than_equal", "less_than_equal", "greater_than", "less_than"):
        msg = msg.replace("Input should be", "must be")
    if "input" in err and kind not in ("missing",):
        value = err["input"]
        if not isinstance(value, dict | list):
            msg = f"{msg} (got {value!r})"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    return loc, msg


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """The keys allowed where an unknown key was found, to name them in the error."""
    current: Any = model
    for part in loc[:-1]:
        fields = getattr(current, "model_fields", {})
        if part not in fields:
            return []
        annotation = fields[part].annotation
        args = getattr(annotation, "__args__", (annotation,))
        current = next((a for a in args if isinstance(a, type) and issubclass(a, BaseModel)), None)
        if current is None:
            return []
    return sorted(getattr(current, "model_fields", {}))


def parse_scenario(raw: Any, source: str = "<scenario>") -> Scenario:
    """Validate an already-parsed YAML document."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InputError(source, "(top level)", f"expected a mapping of keys, got {type(raw).__name__}")
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        errors = exc.errors()
        loc, msg = _describe(errors[0])
        if errors[0]["type"] == "extra_forbidden":
            allowed = _allowed_keys(Scenario, tuple(errors[0]["loc"]))
            if allowed:
                msg = f"unknown key; allowed: {', '.join(allowed)}"
        more = f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
        raise InputError(source, loc, msg + more) from None



def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file. ``overrides`` are dotted keys (``wind.speed_kt``) applied
    to the YAML before validation, for sweeps and the CLI's ``--set``."""
    path = resolve_scenario_path(path)
    raw = load_yaml(path)
    if overrides:
        raw = apply_overrides(raw if raw is not None else {}, overrides, str(path))
    return parse_scenario(raw, str(path))


def resolve_scenario_path(path: str | Path) -> Path:
    """A scenario file, or the name of a shipped one (``default`` -> the packaged default.yaml),
    from any working directory. A file of that name in the working directory wins."""
    p = Path(path)
    if p.is_file():
        return p
    return paths.shipped(p, SCENARIO_DIR, ".yaml") or p


def shipped_scenarios() -> list[tuple[str, str]]:
    """(name, description) of every scenario in scenarios/."""
    out = []
    for path in sorted(SCENARIO_DIR.glob("*.yaml")):
        try:
            raw = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
            desc = str(raw.get("description", "")).strip().splitlines()[0] if raw.get("description") else ""
        except yaml.YAMLError:
            desc = "(invalid YAML)"
        out.append((path.stem, desc))
    return out
