"""WGS84 geodesy: geodetic <-> ECEF <-> local ENU, in metres and degrees.

The flight controller navigates in a local East-North-Up tangent frame anchored at a reference
point (home, or the landing threshold); the hall uses the same functions to build the world.
Exact ellipsoidal formulas (no flat-earth shortcut), so positions agree with JSBSim's geodetic
output to millimetres over an approach of tens of kilometres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WGS84_A = 6378137.0  # semi-major axis, m
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
    """Geodetic latitude/longitude (deg) and ellipsoidal height (m) -> ECEF (3,) in metres."""
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    sin_lat = math.sin(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    x = (n + alt_m) * math.cos(lat) * math.cos(lon)
    y = (n + alt_m) * math.cos(lat) * math.sin(lon)
    z = (n * (1.0 - WGS84_E2) + alt_m) * sin_lat
    return np.array([x, y, z])


def ecef_to_geodetic(xyz: np.ndarray) -> tuple[float, float, float]:
    """ECEF (3,) metres -> (lat_deg, lon_deg, alt_m): Bowring's start, then fixed-point refinement."""
    x, y, z = (float(v) for v in xyz)
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    theta = math.atan2(z * WGS84_A, p * WGS84_B)
    lat = math.atan2(
        z + WGS84_EP2 * WGS84_B * math.sin(theta) ** 3,
        p - WGS84_E2 * WGS84_A * math.cos(theta) ** 3,
    )
    alt = 0.0
    for _ in range(3):  # Bowring is good to ~1e-9 rad; the refinement makes it exact to rounding
        sin_lat = math.sin(lat)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        # Height from the component that is well conditioned at this latitude.
        if abs(lat) < math.radians(45.0):
            alt = p / math.cos(lat) - n
        else:
            alt = z / sin_lat - n * (1.0 - WGS84_E2)
        lat = math.atan2(z, p * (1.0 - WGS84_E2 * n / (n + alt)))
    return math.degrees(lat), math.degrees(lon), alt


def enu_rotation(lat_deg: float, lon_deg: float) -> np.ndarray:
    """Rows are the E, N, U unit vectors expressed in ECEF."""
    lat = math.radians(lat_deg)
    lon = math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return np.array(
        [
            [-so, co, 0.0],
            [-sl * co, -sl * so, cl],
            [cl * co, cl * so, sl],
        ]
    )


@dataclass(frozen=True)
class EnuFrame:
    """A local East-North-Up frame anchored at a geodetic point."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat0_deg <= 90.0 and -180.0 <= self.lon0_deg <= 360.0):
            raise ValueError(f"EnuFrame origin out of range: lat {self.lat0_deg}, lon {self.lon0_deg}")
        object.__setattr__(self, "_origin", geodetic_to_ecef(self.lat0_deg, self.lon0_deg, self.alt0_m))
        object.__setattr__(self, "_rot", enu_rotation(self.lat0_deg, self.lon0_deg))

    def to_enu(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """Geodetic -> ENU (3,) metres relative to the origin."""
        d = geodetic_to_ecef(lat_deg, lon_deg, alt_m) - self._origin  # type: ignore[attr-defined]
        return self._rot @ d  # type: ignore[attr-defined]

    def to_geodetic(self, enu: np.ndarray) -> tuple[float, float, float]:
        """ENU (3,) metres -> (lat_deg, lon_deg, alt_m)."""
        ecef = self._origin + self._rot.T @ np.asarray(enu, dtype=float)  # type: ignore[attr-defined]
        return ecef_to_geodetic(ecef)


def bearing_deg(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Initial true bearing from point 1 to point 2 (deg, 0..360), via the local ENU frame."""
    e, n, _ = EnuFrame(lat1, lon1, 0.0).to_enu(lat2, lon2, 0.0)
    return math.degrees(math.atan2(e, n)) % 360.0


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def wrap_180(angle_deg: float) -> float:
    """Wrap an angle to (-180, 180]."""
    a = (angle_deg + 180.0) % 360.0 - 180.0
    return 180.0 if a == -180.0 else a
