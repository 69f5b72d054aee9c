"""Plain types that scenes/ draws from and returns.

The hall (sitl/) builds these from the scenario and the runway data; scenes/ never imports the
hall. Everything is a frozen dataclass with units in the field names.

Frame convention used by the whole project: local ENU (x east, y north, z up, metres) with the
origin at the *landing threshold* of the landing runway, at runway elevation. The landing runway
runs from the threshold along ``heading_deg`` (true, the landing direction). Along that axis the
paved surface spans ``-displaced_threshold_m .. length_m - displaced_threshold_m``.

Camera convention: OpenCV (x right, y down, z forward); ``CameraPose.rotation`` maps camera
coordinates to ENU (``p_enu = R @ p_cam + position_enu_m``). Pixel centres are at integer
coordinates, as in OpenCV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from scenes.assets import Asset

# Runway surfaces scenes draws (``scenes.surfaces`` holds how each looks). The paved ones carry
# Annex 14 paint; grass, gravel and dirt carry none, only white edge markers.
Surface = Literal[
    "asphalt", "concrete", "asphalt-worn", "concrete-patched", "grass-edge", "grass", "gravel", "dirt"
]
SURFACES: tuple[str, ...] = (
    "asphalt", "concrete", "asphalt-worn", "concrete-patched", "grass-edge", "grass", "gravel", "dirt"
)
UNPAVED_SURFACES: tuple[str, ...] = ("grass", "gravel", "dirt")
# Runway classes of ICAO Annex 14 Vol I ch. 5 that decide the marks (``scenes.runway_class``).
RunwayClass = Literal["non-instrument", "non-precision", "precision"]
RUNWAY_CLASSES: tuple[str, ...] = ("non-instrument", "non-precision", "precision")
Mount = Literal["nose", "belly"]
ApproachLights = Literal["auto", "none", "simple", "cat1", "cat2"]
APPROACH_LIGHTS: tuple[str, ...] = ("auto", "none", "simple", "cat1", "cat2")


class SurfaceId(IntEnum):
    """Values of ``Frame.ids``: what each pixel shows (the id table)."""

    SKY = 0
    GRASS = 1  # ground: grass and fields
    RUNWAY = 2  # paved surface of the landing runway, unpainted
    MARKING = 3  # paint on the landing runway
    TAXIWAY = 4
    APRON = 5
    BUILDING = 6
    TREE = 7
    OTHER_RUNWAY = 8  # any other runway of the airport, paint included
    AIRFRAME = 9  # the aircraft's own nose, seen by a nose camera
    # reserved for [G2]/[G1] (runway furniture and the ground under the approach); assigned here
    # once so that the rooms' changes agree on the numbers
    SHOULDER = 10  # paved shoulder beside a runway
    PAD = 11  # blast pad, turn pad, stopway (paved, not for landing)
    LIGHT = 12  # light fittings and approach-light structures
    WATER = 13  # sea, bays, lakes
    TERRAIN = 14  # ground outside the airfield's flat area (hills, ridges)
    TAXIWAY_PAINT = 15  # paint on taxiways and aprons


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class RunwayGeometry:
    """One runway, placed in the airport's ENU frame.

    For the landing runway ``threshold_enu_m`` is (0, 0, 0) and ``heading_deg`` the landing
    direction. Other runways carry their own landing threshold position and heading.
    """

    designator: str  # e.g. "17", "16L", "05"
    opposite_designator: str  # e.g. "35", "34R", "23"
    width_m: float
    length_m: float  # full paved length
    displaced_threshold_m: float = 0.0  # landing threshold distance from the paved start
    opposite_displaced_threshold_m: float = 0.0
    heading_deg: float = 0.0  # true, landing direction
    threshold_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    surface: Surface = "asphalt"
    lighted: bool = True
    runway_class: RunwayClass | None = None  # None: inferred (scenes.runway_class.infer_runway_class)
    approach_lights: ApproachLights = "auto"  # lighting system type; auto: scenes.lights.approach_type

    def __post_init__(self) -> None:
        _check(
            self.approach_lights in APPROACH_LIGHTS,
            f"approach_lights must be one of {APPROACH_LIGHTS}, got {self.approach_lights!r}",
        )
        _check(self.width_m > 0 and math.isfinite(self.width_m), f"width_m must be > 0, got {self.width_m}")
        _check(self.length_m > 0 and math.isfinite(self.length_m), f"length_m must be > 0, got {self.length_m}")
        _check(
            0 <= self.displaced_threshold_m < self.length_m,
            f"displaced_threshold_m must be in [0, length_m), got {self.displaced_threshold_m}",
        )
        _check(
            0 <= self.opposite_displaced_threshold_m < self.length_m - self.displaced_threshold_m,
            f"opposite_displaced_threshold_m out of range: {self.opposite_displaced_threshold_m}",
        )
        _check(self.surface in SURFACES, f"surface must be one of {SURFACES}, got {self.surface!r}")
        _check(
            self.runway_class is None or self.runway_class in RUNWAY_CLASSES,
            f"runway_class must be None or one of {RUNWAY_CLASSES}, got {self.runway_class!r}",
        )
        _check(len(self.threshold_enu_m) == 3, f"threshold_enu_m must have 3 values, got {self.threshold_enu_m}")
        _check(bool(self.designator), "designator must not be empty")

    @property
    def axis_enu(self) -> np.ndarray:
        """Unit vector (3,) along the landing direction."""
        h = math.radians(self.heading_deg)
        return np.array([math.sin(h), math.cos(h), 0.0])

    @property
    def right_enu(self) -> np.ndarray:
        """Unit vector (3,) to the right of the landing direction."""
        h = math.radians(self.heading_deg)
        return np.array([math.cos(h), -math.sin(h), 0.0])

    @property
    def landing_distance_available_m(self) -> float:
        return self.length_m - self.displaced_threshold_m - self.opposite_displaced_threshold_m

    @property
    def paved(self) -> bool:
        """False for grass, gravel and dirt: no paint, edge markers instead."""
        return self.surface not in UNPAVED_SURFACES

    def to_enu(self, along_m: np.ndarray, right_m: np.ndarray) -> np.ndarray:
        """Runway-frame (along, right) points → ENU, shape (..., 3)."""
        a = np.asarray(along_m, dtype=np.float64)[..., None]
        r = np.asarray(right_m, dtype=np.float64)[..., None]
        return np.asarray(self.threshold_enu_m) + a * self.axis_enu + r * self.right_enu

    def paved_corners_enu(self) -> np.ndarray:
        """(4, 3) corners of the paved surface: near-left, near-right, far-right, far-left."""
        s0, s1 = -self.displaced_threshold_m, self.length_m - self.displaced_threshold_m
        h = self.width_m / 2
        return self.to_enu(np.array([s0, s0, s1, s1]), np.array([-h, h, h, -h]))


@dataclass(frozen=True)
class Airport:
    """The landing runway, the other runways, a seed for the procedural surroundings, and
    optional mesh files placed in the scene (``scenes.assets.Asset``)."""

    icao: str
    runway: RunwayGeometry
    other_runways: tuple[RunwayGeometry, ...] = ()
    seed: int = 0
    buildings: bool = True
    trees: bool = True
    assets: tuple[Asset, ...] = ()
    terrain: TerrainGrid | None = None  # None: flat ground at the threshold's elevation to the horizon
    imagery: Orthophoto | None = None  # None: procedural ground only
    imagery_runways: bool = False  # the imagery shows the runways: draw their ids, not their colour
    lamps: bool = True  # False: the lamps are not lit (fittings, surroundings and all else unchanged)
    shoulders: bool | None = None  # paved shoulders on 45-60 m runways; None: at large airports (scenes.furniture)

    def __post_init__(self) -> None:
        from scenes.assets import Asset  # scenes.assets imports this module

        _check(isinstance(self.assets, tuple), f"assets must be a tuple, got {type(self.assets).__name__}")
        _check(
            all(isinstance(a, Asset) for a in self.assets),
            "assets must hold scenes.assets.Asset values",
        )
        _check(self.shoulders in (None, True, False), f"shoulders must be None, True or False, got {self.shoulders!r}")
        _check(isinstance(self.lamps, bool), f"lamps must be True or False, got {self.lamps!r}")
        _check(
            tuple(self.runway.threshold_enu_m) == (0.0, 0.0, 0.0),
            f"the landing runway's threshold must be the ENU origin, got {self.runway.threshold_enu_m}",
        )


@dataclass(frozen=True, eq=False)  # arrays inside: hashed by identity, so an Airport holding one stays a dict key
class TerrainGrid:
    """The ground under the approach on a regular ENU grid (the hall resamples a user's elevation
    model or draws a seeded relief into it; scenes/ draws it and sitl/ flies over it).

    ``heights_m[i, j]`` is the ground height, in metres above the landing threshold's elevation, at
    east = ``east_min_m + j * spacing_m``, north = ``north_min_m + i * spacing_m`` (row 0 is the
    south edge). ``water`` marks cells that are sea or lake. Outside the grid the height is the
    nearest edge value.
    """

    heights_m: np.ndarray  # (rows, cols) float32
    east_min_m: float
    north_min_m: float
    spacing_m: float
    water: np.ndarray | None = None  # (rows, cols) bool

    def __post_init__(self) -> None:
        h = np.asarray(self.heights_m)
        _check(h.ndim == 2 and min(h.shape) >= 2, f"heights_m must be 2-D, at least 2×2, got {h.shape}")
        _check(bool(np.all(np.isfinite(h))), "heights_m must be finite everywhere")
        _check(self.spacing_m > 0 and math.isfinite(self.spacing_m), f"spacing_m must be > 0, got {self.spacing_m}")
        if self.water is not None:
            _check(np.asarray(self.water).shape == h.shape, "water must have the shape of heights_m")

    def height_at(self, east_m: np.ndarray | float, north_m: np.ndarray | float) -> np.ndarray:
        """Bilinear ground height at ENU (east, north), clamped to the grid's edge."""
        h = np.asarray(self.heights_m, dtype=np.float64)
        rows, cols = h.shape
        fx = np.clip((np.asarray(east_m, dtype=np.float64) - self.east_min_m) / self.spacing_m, 0, cols - 1)
        fy = np.clip((np.asarray(north_m, dtype=np.float64) - self.north_min_m) / self.spacing_m, 0, rows - 1)
        x0 = np.minimum(np.floor(fx).astype(int), cols - 2)
        y0 = np.minimum(np.floor(fy).astype(int), rows - 2)
        tx, ty = fx - x0, fy - y0
        top = h[y0 + 1, x0] * (1 - tx) + h[y0 + 1, x0 + 1] * tx
        bottom = h[y0, x0] * (1 - tx) + h[y0, x0 + 1] * tx
        return bottom * (1 - ty) + top * ty


@dataclass(frozen=True, eq=False)  # as TerrainGrid: identity hash
class Orthophoto:
    """A user's aerial image resampled to an ENU-aligned grid: ``rgb[0]`` is the north edge
    (image order), covering east ``east_min_m..east_max_m`` and north ``north_min_m..north_max_m``."""

    rgb: np.ndarray  # (H, W, 3) uint8
    east_min_m: float
    north_min_m: float
    east_max_m: float
    north_max_m: float

    def __post_init__(self) -> None:
        a = np.asarray(self.rgb)
        _check(a.ndim == 3 and a.shape[2] == 3 and a.dtype == np.uint8, f"rgb must be (H, W, 3) uint8, got {a.shape}")
        _check(self.east_max_m > self.east_min_m and self.north_max_m > self.north_min_m, "the extent is empty")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics and a lens model (``scenes.lens``), with OpenCV's coefficient names.

    ``model``: "pinhole", "brown" (Brown–Conrady k1, k2, p1, p2, k3 as ``cv2.projectPoints``) or
    "fisheye" (Kannala–Brandt k1..k4 as ``cv2.fisheye``; all zero is the equidistant fisheye).
    None infers "brown" from any non-zero k1, k2, p1, p2, k3 and "pinhole" otherwise (what the
    class meant when it had only k1, k2). p1, p2 belong to brown only, k4 to fisheye only.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    model: str | None = None

    def __post_init__(self) -> None:
        _check(self.width >= 8 and self.height >= 8, f"image size must be at least 8×8, got {self.width}×{self.height}")
        _check(self.fx > 0 and self.fy > 0, f"focal lengths must be > 0, got {self.fx}, {self.fy}")
        coeffs = (self.k1, self.k2, self.p1, self.p2, self.k3, self.k4)
        _check(all(math.isfinite(c) for c in coeffs), f"distortion coefficients must be finite, got {coeffs}")
        model = self.model
        if model is None:
            model = "brown" if any(c != 0.0 for c in coeffs[:5]) else "pinhole"
            _check(self.k4 == 0.0, "k4 is a fisheye coefficient: set model='fisheye'")
            object.__setattr__(self, "model", model)
        _check(model in ("pinhole", "brown", "fisheye"),
               f"lens model must be pinhole, brown or fisheye, got {model!r}")
        if model == "pinhole":
            _check(all(c == 0.0 for c in coeffs), f"a pinhole lens takes no distortion coefficients, got {coeffs}")
        elif model == "brown":
            _check(self.k4 == 0.0, f"k4 is a fisheye coefficient, not brown's (k1, k2, p1, p2, k3); got {self.k4}")
        else:
            _check(self.p1 == 0.0 and self.p2 == 0.0,
                   f"the fisheye model has no tangential terms (p1, p2); got {self.p1}, {self.p2}")

    @classmethod
    def from_fov(
        cls, width: int = 1280, height: int = 720, hfov_deg: float = 60.0, k1: float = 0.0, k2: float = 0.0,
        *, p1: float = 0.0, p2: float = 0.0, k3: float = 0.0, k4: float = 0.0, model: str | None = None,
    ) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre. For a fisheye, ``hfov_deg`` is the
        field across the image width through the lens (the ray at the left and right edge)."""
        if model == "fisheye":
            _check(0 < hfov_deg < 180, f"hfov_deg must be in (0, 180) for a fisheye, got {hfov_deg}")
            t = math.radians(hfov_deg) / 2
            t2 = t * t
            theta_d = t * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
            _check(theta_d > 0, f"the fisheye coefficients fold the edge of the field back (θd = {theta_d:.3g})")
            f = (width / 2) / theta_d
        else:
            _check(0 < hfov_deg < 170, f"hfov_deg must be in (0, 170), got {hfov_deg}")
            f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2, k1, k2, p1, p2, k3, k4, model)

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the conventional name
        """(3, 3) camera matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def lens_coeffs(self) -> tuple[float, ...]:
        """The model's coefficients in OpenCV's order: (k1, k2, p1, p2, k3) or fisheye (k1, k2, k3, k4)."""
        if self.model == "fisheye":
            return (self.k1, self.k2, self.k3, self.k4)
        return (self.k1, self.k2, self.p1, self.p2, self.k3)

    @property
    def dist_coeffs(self) -> np.ndarray:
        """OpenCV distortion vector: (5,) (k1, k2, p1, p2, k3), or (4,) (k1..k4) for a fisheye."""
        return np.array(self.lens_coeffs)

    @property
    def hfov_deg(self) -> float:
        if self.model == "fisheye":
            return math.degrees(2 * _fisheye_theta(self.width / 2 / self.fx, self.lens_coeffs))
        return math.degrees(2 * math.atan(self.width / 2 / self.fx))

    @property
    def vfov_deg(self) -> float:
        if self.model == "fisheye":
            return math.degrees(2 * _fisheye_theta(self.height / 2 / self.fy, self.lens_coeffs))
        return math.degrees(2 * math.atan(self.height / 2 / self.fy))

    @property
    def distorted(self) -> bool:
        """Not a plain pinhole: a fisheye always is, even with all coefficients zero."""
        return self.model != "pinhole"

    def scaled(self, factor: int) -> CameraIntrinsics:
        """The same camera on a sensor ``factor`` times finer: pixel (u, v) here covers the
        factor × factor block whose centre is factor·u + (factor - 1)/2 there."""
        _check(isinstance(factor, int) and factor >= 1, f"factor must be an integer >= 1, got {factor!r}")
        if factor == 1:
            return self
        off = (factor - 1) / 2
        return CameraIntrinsics(self.width * factor, self.height * factor, self.fx * factor, self.fy * factor,
                                self.cx * factor + off, self.cy * factor + off, self.k1, self.k2, self.p1, self.p2,
                                self.k3, self.k4, self.model)


def _fisheye_theta(theta_d: float, coeffs: tuple[float, ...]) -> float:
    """Kannala–Brandt inverse for one radius (Newton; scenes.lens has the vectorised one)."""
    k1, k2, k3, k4 = coeffs
    t = theta_d
    for _ in range(30):
        t2 = t * t
        f = t * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d
        df = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        t -= f / df if abs(df) > 1e-12 else 0.0
    return t


@dataclass(frozen=True)
class CameraPose:
    """Camera position in ENU and rotation world_from_camera (OpenCV camera axes)."""

    position_enu_m: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]  # 3×3, row-major

    def __post_init__(self) -> None:
        p = np.asarray(self.position_enu_m, dtype=np.float64)
        _check(
            p.shape == (3,) and bool(np.all(np.isfinite(p))),
            f"position_enu_m must be 3 finite values, got {self.position_enu_m}",
        )
        r = np.asarray(self.rotation, dtype=np.float64)
        _check(r.shape == (3, 3), f"rotation must be 3×3, got shape {r.shape}")
        _check(
            bool(np.allclose(r.T @ r, np.eye(3), atol=1e-6)) and np.linalg.det(r) > 0,
            "rotation must be a proper rotation matrix (orthonormal, det +1)",
        )

    @classmethod
    def from_arrays(cls, position_enu_m: np.ndarray, rotation: np.ndarray) -> CameraPose:
        p = np.asarray(position_enu_m, dtype=np.float64).reshape(-1)
        r = np.asarray(rotation, dtype=np.float64)
        _check(p.shape == (3,), f"position_enu_m must have shape (3,), got {p.shape}")
        _check(r.shape == (3, 3), f"rotation must have shape (3, 3), got {r.shape}")
        return cls(tuple(float(v) for v in p), tuple(tuple(float(v) for v in row) for row in r))

    @property
    def position(self) -> np.ndarray:
        return np.asarray(self.position_enu_m, dtype=np.float64)

    @property
    def R(self) -> np.ndarray:  # noqa: N802
        """(3, 3) world_from_camera."""
        return np.asarray(self.rotation, dtype=np.float64)


@dataclass(frozen=True)
class Weather:
    """Weather and light. Visibility sets the fog by Koschmieder: β = 3.912 / visibility_m."""

    visibility_m: float = 40_000.0
    fog_colour_rgb: tuple[float, float, float] | None = None  # linear 0..1; None: from the sky
    rain: float = 0.0  # 0..1
    snow: float = 0.0  # 0..1, falling snow
    snow_cover: float = 0.0  # 0..1, snow lying on the grass and the runway edges
    wet_runway: bool | None = None  # None: wet when rain > 0.2
    sun_azimuth_deg: float = 200.0  # true, clockwise from north
    sun_elevation_deg: float = 35.0
    night: bool = False
    overcast: float = 0.0  # 0..1
    auto_exposure: bool = True
    exposure: float = 1.0  # multiplies the auto (or fixed) exposure
    seed: int = 0  # lens drops and other weather randomness that persists over a run
    turbidity: float | None = None  # Preetham's physical sky at this turbidity (1.7..10); None: the gradient sky
    clouds: Literal["none", "broken", "overcast", "cumulus"] = "none"  # a seeded layer that shades the ground
    cloud_base_m: float | None = None  # above the threshold; None: the kind's typical base

    def __post_init__(self) -> None:
        _check(
            self.visibility_m > 0 and not math.isnan(self.visibility_m),
            f"visibility_m must be > 0, got {self.visibility_m}",
        )
        for name in ("rain", "snow", "snow_cover", "overcast"):
            v = getattr(self, name)
            _check(0.0 <= v <= 1.0, f"{name} must be in [0, 1], got {v}")
        _check(
            -90 <= self.sun_elevation_deg <= 90, f"sun_elevation_deg must be in [-90, 90], got {self.sun_elevation_deg}"
        )
        _check(self.exposure > 0, f"exposure must be > 0, got {self.exposure}")
        if self.fog_colour_rgb is not None:
            _check(len(self.fog_colour_rgb) == 3, "fog_colour_rgb must have 3 values")
        if self.turbidity is not None:
            _check(1.7 <= self.turbidity <= 10.0, f"turbidity must be in [1.7, 10], got {self.turbidity}")
        _check(self.clouds in ("none", "broken", "overcast", "cumulus"),
               f"clouds must be none, broken, overcast or cumulus, got {self.clouds!r}")
        if self.cloud_base_m is not None:
            _check(50.0 <= self.cloud_base_m <= 12_000.0,
                   f"cloud_base_m must be in [50, 12000], got {self.cloud_base_m}")

    @property
    def beta_per_m(self) -> float:
        """Koschmieder extinction coefficient (contrast threshold 2 %)."""
        return 3.912 / self.visibility_m

    @property
    def is_wet(self) -> bool:
        return self.rain > 0.2 if self.wet_runway is None else self.wet_runway

    @property
    def is_dark(self) -> bool:
        return self.night or self.sun_elevation_deg < -4.0


@dataclass(frozen=True)
class CameraModel:
    """Image-model options applied after the render (scenes.camera)."""

    mount: Mount = "belly"
    noise_sigma: float = 0.0  # Gaussian sensor noise, in 8-bit grey levels
    motion_blur_px: float = 0.0  # length of a linear blur, pixels
    motion_blur_angle_deg: float = 0.0  # direction in the image, 0 = along +x
    nose_top_deg: float = 3.5  # nose camera: the nose's top edge, degrees below the optical axis
    msaa_samples: int = 0  # 0 (off), 2 or 4
    anisotropy: int = 8  # taps of the runway-paint filter along the view direction (1 = plain trilinear)
    # the sensor and the link (scenes.sensor): draw supersample× finer and average down to the
    # intrinsics' size; colour or grey; the video encoder's round trip
    supersample: int = 1
    sensor: Literal["colour", "grey"] = "colour"
    compression: str = "none"  # none | jpeg:Q | h264:KBPS
    frame_rate_hz: float = 30.0  # for h264: the bits of one frame are KBPS / frame rate
    # behind a windscreen (scenes.windscreen): the cockpit's reflection, rain on the glass, a wiper
    windscreen: bool = False
    wiper_phase: float | None = None  # 0..1 through the wiper's cycle; None: no wiper

    def __post_init__(self) -> None:
        _check(self.mount in ("nose", "belly"), f"mount must be 'nose' or 'belly', got {self.mount!r}")
        _check(self.noise_sigma >= 0, f"noise_sigma must be >= 0, got {self.noise_sigma}")
        _check(self.motion_blur_px >= 0, f"motion_blur_px must be >= 0, got {self.motion_blur_px}")
        _check(self.msaa_samples in (0, 2, 4), f"msaa_samples must be 0, 2 or 4, got {self.msaa_samples}")
        _check(1 <= self.anisotropy <= 16, f"anisotropy must be in 1..16, got {self.anisotropy}")
        _check(isinstance(self.supersample, int) and 1 <= self.supersample <= 8,
               f"supersample must be an integer in 1..8, got {self.supersample!r}")
        _check(self.sensor in ("colour", "grey"), f"sensor must be 'colour' or 'grey', got {self.sensor!r}")
        from scenes.sensor import parse_compression  # noqa: PLC0415 - cv2 only when a model is built

        parse_compression(self.compression)
        _check(self.frame_rate_hz > 0, f"frame_rate_hz must be > 0, got {self.frame_rate_hz}")
        if self.wiper_phase is not None:
            _check(self.windscreen, "wiper_phase needs windscreen=True (the wiper is on the windscreen)")
            _check(0.0 <= self.wiper_phase < 1.0, f"wiper_phase must be in [0, 1), got {self.wiper_phase}")


@dataclass(frozen=True)
class Frame:
    """One rendered frame.

    rgb: (H, W, 3) uint8. ids: (H, W) uint8 ``SurfaceId`` values or None. depth: (H, W) float32,
    metres along the optical axis (camera z), ``inf`` for the sky, or None.
    """

    rgb: np.ndarray
    ids: np.ndarray | None = None
    depth: np.ndarray | None = None
    meta: dict = field(default_factory=dict, compare=False)
