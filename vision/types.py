"""Plain data the vision pipeline takes and returns: intrinsics, telemetry, lines, detections.

Conventions used throughout ``vision/``:

* Pixels are ``(u, v)``: u to the right, v down, pixel centres at integers (OpenCV).
* A line is ``(r, theta)`` with ``u cos(theta) + v sin(theta) = r`` in full-frame pixels (origin at
  pixel (0, 0)), theta canonical in ``[-pi/2, pi/2)``. OpenCV's ``HoughLines`` uses the same
  equation with theta in ``[0, pi)``; we move near-vertical lines (OpenCV's theta near 0 *or* near pi)
  to theta near 0 so a runway sideline never jumps across the wrap. ``theta`` is then the line's
  angle from the vertical, positive when the top leans right (u grows going up the image: the
  left sideline of a runway ahead has theta > 0, the right one theta < 0), and "within 45 degrees of vertical" is
  ``|theta| <= pi/4``, which is the paper's ``theta in [pi/4, 3pi/4]`` for the line direction.
* Runway polygons are ``(4, 2)`` float64 in the order near-left, near-right, far-right, far-left
  (as seen from the approach): the near edge is the landing threshold.
* Camera axes are OpenCV's: x right, y down, z forward.
* With a distorted lens (``Intrinsics.distorted``) the pipeline fits its lines in the *undistorted*
  image (the pinhole image with the same K, :mod:`vision.lens`), where a sideline is straight:
  a :class:`Detection` with ``undistorted`` True has its lines (and their segments) in those
  pixels, its RoI in the camera's own pixels. :func:`vision.overlay.draw_overlay` draws such lines
  back as curves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

__all__ = [
    "LENS_MODELS",
    "Detection",
    "FrameError",
    "HoughLine",
    "Intrinsics",
    "Line",
    "Roi",
    "Sideline",
    "Status",
    "Telemetry",
]


class FrameError(ValueError):
    """A frame the pipeline cannot use (None, wrong shape or dtype, non-finite); says what it got."""


def _wrap_half_pi(theta: float) -> tuple[float, bool]:
    """theta mod pi into [-pi/2, pi/2), and whether an odd number of half-turns was removed."""
    k = math.floor((theta + math.pi / 2) / math.pi)
    return theta - k * math.pi, bool(k % 2)


@dataclass(frozen=True)
class Line:
    """An image line ``u cos(theta) + v sin(theta) = r`` (full-frame pixels, theta in radians).

    Built through :meth:`canonical` the pair is unique: theta in ``[-pi/2, pi/2)``; a line
    ``(r, theta)`` is the same line as ``(-r, theta +- pi)``.
    """

    r: float
    theta: float

    @classmethod
    def canonical(cls, r: float, theta: float) -> Line:
        th, flipped = _wrap_half_pi(float(theta))
        return cls(-float(r) if flipped else float(r), th)

    @property
    def normal(self) -> np.ndarray:
        """(2,) unit normal ``(cos theta, sin theta)``."""
        return np.array([math.cos(self.theta), math.sin(self.theta)])

    @property
    def direction(self) -> np.ndarray:
        """(2,) unit direction pointing up the image (v decreasing) for near-vertical lines."""
        return np.array([math.sin(self.theta), -math.cos(self.theta)])

    def homogeneous(self) -> np.ndarray:
        """(3,) ``(a, b, c)`` with ``a u + b v + c = 0``."""
        return np.array([math.cos(self.theta), math.sin(self.theta), -self.r])

    def u_at(self, v: float) -> float:
        """u where the line crosses row ``v`` (inf for an exactly horizontal line)."""
        c = math.cos(self.theta)
        return (self.r - v * math.sin(self.theta)) / c if abs(c) > 1e-12 else math.inf

    def distance(self, uv: np.ndarray) -> np.ndarray:
        """Signed distance (px) of ``(..., 2)`` points from the line."""
        uv = np.asarray(uv, dtype=np.float64)
        return uv[..., 0] * math.cos(self.theta) + uv[..., 1] * math.sin(self.theta) - self.r

    @property
    def angle_from_vertical_deg(self) -> float:
        return math.degrees(self.theta)


LENS_MODELS = ("pinhole", "brown", "fisheye")


@dataclass(frozen=True)
class Intrinsics:
    """Camera intrinsics as the onboard computer knows them.

    Attributes:
        K: ``(3, 3)`` float64 camera matrix.
        dist: ``(N,)`` distortion coefficients of ``model``: none or zeros for ``"pinhole"``;
            OpenCV's ``k1, k2, p1, p2[, k3[, ...]]`` (N in 4, 5, 8, 12, 14) for ``"brown"``;
            ``k1..k4`` (N = 4) for ``"fisheye"`` (Kannala-Brandt, OpenCV's ``cv2.fisheye``).
        width, height: image size in pixels the intrinsics belong to; frames must match it.
        model: the lens model (see :mod:`vision.lens`); None infers ``"pinhole"`` from all-zero
            coefficients and ``"brown"`` otherwise (what this class meant before it had a model).
    """

    K: np.ndarray
    dist: np.ndarray | None
    width: int
    height: int
    model: str | None = None

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ValueError(f"K must be a finite (3, 3) matrix, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1.0) > 1e-9 or np.any(K[2, :2] != 0):
            raise ValueError(f"K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {K.tolist()}")
        model = self.model
        if model is not None and model not in LENS_MODELS:
            raise ValueError(f"lens model must be one of {', '.join(LENS_MODELS)}, got {model!r}")
        if self.dist is None:
            dist = np.zeros(4 if model == "fisheye" else 5)
        else:
            dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(dist)):
            raise ValueError(f"distortion coefficients must be finite, got {dist.tolist()}")
        if model is None:
            model = "brown" if np.any(dist != 0) else "pinhole"
        if model == "fisheye" and dist.size != 4:
            raise ValueError(f"the fisheye model takes 4 coefficients (k1, k2, k3, k4), got {dist.size}")
        if model == "brown" and dist.size not in (4, 5, 8, 12, 14):
            raise ValueError("the brown model takes 4, 5, 8, 12 or 14 coefficients (k1, k2, p1, p2[, k3, ...]), "
                             f"got {dist.size}")
        if model == "pinhole":
            if np.any(dist != 0):
                raise ValueError(f"the pinhole model has no distortion, got coefficients {dist.tolist()}")
            dist = np.zeros(5)
        if int(self.width) < 8 or int(self.height) < 8:
            raise ValueError(f"image size must be at least 8x8, got {self.width}x{self.height}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def pinhole(cls, K: np.ndarray, width: int, height: int) -> Intrinsics:
        return cls(K, None, width, height, "pinhole")

    @classmethod
    def brown(cls, K: np.ndarray, coeffs: tuple[float, ...] | np.ndarray, width: int, height: int) -> Intrinsics:
        """OpenCV's model: ``coeffs`` = ``(k1, k2, p1, p2[, k3[, k4, k5, k6, ...]])``."""
        return cls(K, np.asarray(coeffs, dtype=np.float64), width, height, "brown")

    @classmethod
    def fisheye(cls, K: np.ndarray, coeffs: tuple[float, ...] | np.ndarray, width: int, height: int) -> Intrinsics:
        """Kannala-Brandt as ``cv2.fisheye``: ``coeffs`` = ``(k1, k2, k3, k4)``."""
        return cls(K, np.asarray(coeffs, dtype=np.float64), width, height, "fisheye")

    @classmethod
    def from_fov(cls, width: int = 1280, height: int = 720, hfov_deg: float = 60.0) -> Intrinsics:
        """Square pixels, principal point at the image centre, no distortion."""
        if not 0 < hfov_deg < 170:
            raise ValueError(f"hfov_deg must be in (0, 170), got {hfov_deg}")
        f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
        return cls(K, np.zeros(5), width, height)

    @property
    def distorted(self) -> bool:
        """The lens bends lines: fisheye (all-zero coefficients are the equidistant fisheye, not a
        pinhole), or brown with a non-zero coefficient."""
        return self.model == "fisheye" or (self.model == "brown" and bool(np.any(self.dist != 0)))

    def rectified(self) -> Intrinsics:
        """The undistorted image's intrinsics: the same K and size, pinhole."""
        return Intrinsics(self.K, None, self.width, self.height, "pinhole")

    def scaled(self, s: float) -> Intrinsics:
        """Intrinsics of the image resized by ``s`` (pixel centres kept at integers); the distortion
        coefficients act on normalised coordinates and carry over."""
        K = self.K.copy()
        K[:2, :2] *= s
        K[:2, 2] = (K[:2, 2] + 0.5) * s - 0.5
        return Intrinsics(K, self.dist, round(self.width * s), round(self.height * s), self.model)


@dataclass(frozen=True)
class Telemetry:
    """What the autopilot tells the vision computer, in the units of the names.

    Attitude is the aircraft's (body FRD against local level): roll positive right wing down,
    pitch positive nose up (MAVLink ATTITUDE, converted from rad). ``height_above_runway_m``
    is above the runway surface (radar altimeter or baro minus the runway elevation); None if
    unknown. ``gnss_lateral_offset_m`` is the GNSS position's offset from the intended runway's
    centreline (vision.layout). The camera mount is part of the vision config, not of telemetry.
    """

    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    height_above_runway_m: float | None = None
    time_s: float | None = None
    crab_deg: float | None = None  # heading minus ground track (+ nose right of the track), from GNSS
    # GNSS position against the intended runway's surveyed threshold (vision.layout): the aircraft's
    # offset (m, + right) from the intended centreline; None when either is unknown
    gnss_lateral_offset_m: float | None = None
    # False: roll and pitch are placeholders (no ATTITUDE received yet); checks that need the true
    # attitude (the RoI against the horizon, vision.pipeline) are then not made
    attitude_known: bool = True

    def __post_init__(self) -> None:
        for name in ("roll_deg", "pitch_deg"):
            v = getattr(self, name)
            if not math.isfinite(v) or abs(v) > 180:
                raise ValueError(f"{name} must be finite and within +-180, got {v}")
        g = self.gnss_lateral_offset_m
        if g is not None and not math.isfinite(g):
            raise ValueError(f"gnss_lateral_offset_m must be None or finite, got {g}")
        h = self.height_above_runway_m
        if h is not None and (not math.isfinite(h) or h < 0):
            raise ValueError(f"height_above_runway_m must be None or finite and >= 0, got {h}")

    @classmethod
    def from_mavlink(cls, attitude: object, height_above_runway_m: float | None = None) -> Telemetry:
        """From a pymavlink ATTITUDE message (``roll``, ``pitch`` in rad, ``time_boot_ms``)."""
        t = getattr(attitude, "time_boot_ms", None)
        return cls(math.degrees(attitude.roll), math.degrees(attitude.pitch),  # type: ignore[attr-defined]
                   height_above_runway_m, None if t is None else t / 1000.0)


class Status(StrEnum):
    """What the pipeline did with a frame.

    DETECTING: the runway was (re-)found by feature matching this frame. TRACKING: CSRT followed it.
    COASTING: no usable measurement (bad frame or nothing found); lines are the Kalman prediction.
    LOST: no runway for too long (or never found); nothing to report.
    """

    DETECTING = "detecting"
    TRACKING = "tracking"
    COASTING = "coasting"
    LOST = "lost"


@dataclass(frozen=True)
class Roi:
    """The runway region of interest in a frame.

    Attributes:
        polygon: ``(4, 2)`` float64 near-left, near-right, far-right, far-left (px).
        bbox: ``(x, y, w, h)`` int box around the polygon, clipped to the frame.
        reference: index of the reference it came from (-1 when only tracked).
        inliers: homography inliers at the last re-detection.
        homography: ``(3, 3)`` reference -> frame at re-detection, None when tracked.
        keyframe: 0 when matched to ``reference`` itself; k when matched to a keyframe, the k-th
            keyframe match since the bank matched ``reference`` (:mod:`vision.roi`).
    """

    polygon: np.ndarray
    bbox: tuple[int, int, int, int]
    reference: int = -1
    inliers: int = 0
    homography: np.ndarray | None = None
    keyframe: int = 0

    @property
    def centre_line(self) -> tuple[np.ndarray, np.ndarray]:
        """``(near, far)`` midpoints of the near and far edges: the runway axis in the RoI."""
        p = self.polygon
        return (p[0] + p[1]) / 2, (p[2] + p[3]) / 2


@dataclass(frozen=True)
class Sideline:
    """A line and the part of it drawn in the image: ``segment`` is ``(2, 2)`` [[u0, v0], [u1, v1]]
    (lower end first), clipped to the RoI box; None if the line misses it."""

    line: Line
    segment: np.ndarray | None = None


@dataclass(frozen=True)
class HoughLine:
    """One Hough line in full-frame coordinates, its votes and the side it was given (-1 left,
    +1 right, 0 dropped by the gate)."""

    line: Line
    votes: int
    side: int = 0


@dataclass(frozen=True)
class Detection:
    """The pipeline's answer for one frame.

    ``left``/``right``/``centreline`` are the Kalman-filtered lines (None before the first
    measurement of that side or when lost); ``measured_*`` the merged Hough lines of this frame;
    ``predicted_*`` the Kalman prediction before this frame's update; ``hough`` every kept Hough
    line. ``lateral_offset_m`` is positive when the aircraft is right of the centreline,
    ``heading_error_deg`` positive when the camera points right of the runway direction; both None
    without intrinsics/telemetry to scale them. ``timings_ms`` has one entry per stage run.
    """

    frame_index: int
    status: Status
    confidence: float
    roi: Roi | None = None
    left: Sideline | None = None
    right: Sideline | None = None
    centreline: Sideline | None = None
    measured_left: Line | None = None
    measured_right: Line | None = None
    predicted_left: Line | None = None
    predicted_right: Line | None = None
    hough: tuple[HoughLine, ...] = ()
    lateral_offset_m: float | None = None
    heading_error_deg: float | None = None
    runway_width_m: float | None = None
    vanishing_point: tuple[float, float] | None = None
    bad_frames: int = 0
    note: str = ""
    undistorted: bool = False  # lines in undistorted-image pixels (see the module docstring)
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.status in (Status.DETECTING, Status.TRACKING)

    def as_record(self) -> dict[str, float | int | str | None]:
        """A flat row for the run's detections table (NaN-free: missing values are None)."""
        def line(prefix: str, s: Sideline | Line | None) -> dict[str, float | None]:
            ln = s.line if isinstance(s, Sideline) else s
            return {f"{prefix}_r_px": None if ln is None else ln.r,
                    f"{prefix}_theta_rad": None if ln is None else ln.theta}

        row: dict[str, float | int | str | None] = {
            "frame_index": self.frame_index,
            "status": self.status.value,
            "confidence": self.confidence,
            "lateral_offset_m": self.lateral_offset_m,
            "heading_error_deg": self.heading_error_deg,
            "bad_frames": self.bad_frames,
            "note": self.note,
        }
        row.update(line("left", self.left))
        row.update(line("right", self.right))
        row.update(line("measured_left", self.measured_left))
        row.update(line("measured_right", self.measured_right))
        if self.roi is not None:
            row.update({f"roi_{k}": v for k, v in zip(("x", "y", "w", "h"), self.roi.bbox, strict=True)})
        row.update({f"ms_{k}": v for k, v in self.timings_ms.items()})
        # the lines above are in the undistorted image (a distorted lens): scored against truth there
        row["undistorted"] = bool(self.undistorted)
        return row
