"""The airport around the landing runway, and which runway the module is tracking.

A reference bank's ``meta`` may carry (both optional, JSON):

* ``threshold``: ``{"lat_deg", "lon_deg", "heading_deg"}``, the intended runway's surveyed landing
  threshold and true landing direction, so GNSS (MAVLink GLOBAL_POSITION_INT) gives the aircraft's
  lateral offset from the intended centreline (:meth:`RunwayLayout.lateral_offset_m`).
* ``layout``: the neighbouring runways, a list of ``{"designator", "lateral_offset_m",
  "along_offset_m", "heading_deg_relative"}``: each one's landing threshold right (+) of the intended
  centreline and along it (+ beyond the intended threshold), and its landing direction against the
  intended one (deg, + clockwise).

The check itself (:func:`tracked_runway`) is part of the decision, see :mod:`vision.decision`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = ["Neighbour", "RunwayLayout", "tracked_runway"]

WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class Neighbour:
    designator: str
    lateral_offset_m: float  # right of the intended centreline, +
    along_offset_m: float = 0.0
    heading_deg_relative: float = 0.0  # its landing direction against the intended one, + clockwise


@dataclass(frozen=True)
class RunwayLayout:
    """The intended runway's threshold (None where the bank does not give it) and its neighbours."""

    threshold_lat_deg: float | None = None
    threshold_lon_deg: float | None = None
    heading_deg: float | None = None
    neighbours: tuple[Neighbour, ...] = ()

    @property
    def has_threshold(self) -> bool:
        return None not in (self.threshold_lat_deg, self.threshold_lon_deg, self.heading_deg)

    def lateral_offset_m(self, lat_deg: float, lon_deg: float) -> float | None:
        """The point's offset (m, + right looking along the landing direction) from the intended
        centreline; None without the threshold. Local tangent plane about the threshold with the
        WGS84 radii of curvature there: within 20 km of it the error is well under a metre, far
        below the half spacing of parallel runways the check needs."""
        if not self.has_threshold:
            return None
        lat0 = math.radians(float(self.threshold_lat_deg))  # type: ignore[arg-type]
        w = 1.0 - WGS84_E2 * math.sin(lat0) ** 2
        meridian_m, normal_m = WGS84_A_M * (1.0 - WGS84_E2) / w ** 1.5, WGS84_A_M / math.sqrt(w)
        north = math.radians(lat_deg - float(self.threshold_lat_deg)) * meridian_m  # type: ignore[arg-type]
        dlon = (lon_deg - float(self.threshold_lon_deg) + 180.0) % 360.0 - 180.0  # type: ignore[arg-type]
        east = math.radians(dlon) * normal_m * math.cos(lat0)
        h = math.radians(float(self.heading_deg))  # type: ignore[arg-type]
        return east * math.cos(h) - north * math.sin(h)  # the right-hand unit vector is (cos h, -sin h) in (E, N)

    @classmethod
    def from_meta(cls, meta: Mapping[str, object], source: str = "reference bank meta") -> RunwayLayout:
        """From a bank's ``meta`` (see the module docstring); ValueError naming ``source`` and the
        field when a value is malformed."""
        thr = meta.get("threshold")
        lat = lon = hdg = None
        if thr is not None:
            if not isinstance(thr, Mapping):
                raise ValueError(f"{source}: threshold must be an object with lat_deg, lon_deg, heading_deg")
            lat = _number(thr, "lat_deg", f"{source}: threshold", -90, 90)
            lon = _number(thr, "lon_deg", f"{source}: threshold", -180, 180)
            hdg = _number(thr, "heading_deg", f"{source}: threshold", -360, 360)
        raw = meta.get("layout", [])
        if not isinstance(raw, Sequence) or isinstance(raw, str):
            raise ValueError(f"{source}: layout must be a list of neighbouring runways, got {type(raw).__name__}")
        out = []
        for k, item in enumerate(raw):
            where = f"{source}: layout[{k}]"
            if not isinstance(item, Mapping):
                raise ValueError(f"{where} must be an object, got {type(item).__name__}")
            des = item.get("designator")
            if not isinstance(des, str) or not des:
                raise ValueError(f"{where}.designator must be a non-empty string, got {des!r}")
            out.append(Neighbour(des, _number(item, "lateral_offset_m", where, -1e5, 1e5),
                                 _number(item, "along_offset_m", where, -1e5, 1e5, 0.0),
                                 _number(item, "heading_deg_relative", where, -180, 180, 0.0)))
        return cls(lat, lon, hdg, tuple(out))


def _number(m: Mapping[str, object], key: str, where: str, lo: float, hi: float,
            default: float | None = None) -> float:
    v = m.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(f"{where}.{key} must be a number in [{lo:g}, {hi:g}], got {v!r}")
    return float(v)


def tracked_runway(seen_centreline_m: float, layout: RunwayLayout,
                   parallel_tol_deg: float = 10.0) -> Neighbour | None:
    """The parallel neighbour whose centreline is nearer than the intended one (0) to
    ``seen_centreline_m`` (the lateral position, right of the intended centreline, of the runway the
    module tracks), or None when the intended runway is the nearest. Neighbours more than
    ``parallel_tol_deg`` off the landing direction are not candidates."""
    best: Neighbour | None = None
    best_d = abs(seen_centreline_m)
    for nb in layout.neighbours:
        if abs(nb.heading_deg_relative) > parallel_tol_deg:
            continue
        d = abs(seen_centreline_m - nb.lateral_offset_m)
        if d < best_d:
            best, best_d = nb, d
    return best
