"""Vendors the coast table into the package (sitl/resources/data/coast-sea-12km.json.gz).

    python tools/vendor_coast_table.py        # or: make vendor-coast

For every airport of the vendored OurAirports runway table with at least one placed runway (both
ends' coordinates), whether the sea (GSHHG full resolution through roaring-landmask, as
``sitl.world.water`` draws it) lies within ``RADIUS_M`` (the default ``scene.terrain_radius_m``)
of any of its runway ends, and how near. ``scene.water: auto`` reads it (``sitl.world.coast``) to
decide, without loading the 9-16 s mask, whether a flat scene gets a grid with the sea.

Sampling: a polar grid centred on the mean of the airport's runway ends, rings every ``RING_M``
out to ``RADIUS_M`` beyond the farthest end, points every ~``STEP_M`` along each ring, kept where
they lie within ``RADIUS_M`` of some end. The distance is from the nearest sea point found to the
nearest end, in km to one decimal: sea narrower than the sampling (a creek, a 200 m channel) can be
missed, and the distance is good to about half a ring. The output is deterministic (sorted, gzip
without a timestamp). Takes a few minutes on one core (land points cost ~4 us each in the mask).
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

DATA = Path(__file__).resolve().parents[1] / "sitl" / "resources" / "data"
RUNWAYS = DATA / "ourairports-runways.parquet"
OUT = DATA / "coast-sea-12km.json.gz"
RADIUS_M = 12000.0
RING_M = 500.0
STEP_M = 300.0
EARTH_R_M = 6371008.8  # mean radius: the local plane is good to well under a sampling step at 12 km
BATCH_POINTS = 2_000_000
MAX_SPREAD_M = 10000.0  # runway ends farther from their mean than this: sampled one by one


def airport_ends(path: Path) -> dict[str, np.ndarray]:
    """Every airport's runway ends (lat, lon) in degrees, for runways with both ends placed."""
    cols = ["airport_ident", "le_latitude_deg", "le_longitude_deg", "he_latitude_deg", "he_longitude_deg"]
    t = pq.read_table(path, columns=cols).to_pydict()
    ends: dict[str, list[tuple[float, float]]] = {}
    for i, ident in enumerate(t["airport_ident"]):
        try:
            pts = [(float(t["le_latitude_deg"][i]), float(t["le_longitude_deg"][i])),
                   (float(t["he_latitude_deg"][i]), float(t["he_longitude_deg"][i]))]
        except (TypeError, ValueError):
            continue  # an end without coordinates: the rig cannot place this runway either
        ends.setdefault(ident.strip().upper(), []).extend(pts)
    return {k: np.array(v) for k, v in sorted(ends.items())}


def polar_offsets(reach_m: float) -> np.ndarray:
    """(east, north) offsets of the polar grid out to ``reach_m``: the centre, then rings."""
    out = [np.zeros((1, 2))]
    for k in range(1, int(math.ceil(reach_m / RING_M)) + 1):
        r = k * RING_M
        n = max(int(math.ceil(2.0 * math.pi * r / STEP_M)), 6)
        a = (np.arange(n) + 0.5 * (k % 2)) * (2.0 * math.pi / n)  # alternate rings staggered
        out.append(np.column_stack([r * np.sin(a), r * np.cos(a)]))
    return np.concatenate(out)


def airport_samples(ends: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample points (lat, lon) around an airport and each point's distance (m) to its nearest end."""
    lon = ends[0, 1] + (ends[:, 1] - ends[0, 1] + 180.0) % 360.0 - 180.0  # one side of the antimeridian
    ends = np.column_stack([ends[:, 0], lon])
    lat0, lon0 = float(ends[:, 0].mean()), float(ends[:, 1].mean())
    k_e = EARTH_R_M * math.cos(math.radians(lat0)) * math.pi / 180.0  # metres per degree of longitude
    k_n = EARTH_R_M * math.pi / 180.0
    ends_en = np.column_stack([(ends[:, 1] - lon0) * k_e, (ends[:, 0] - lat0) * k_n])
    spread = float(np.hypot(ends_en[:, 0], ends_en[:, 1]).max())
    if spread > MAX_SPREAD_M:  # ends far apart (a few rows of the data are wrong): each end on its own
        parts = [airport_samples(ends[i:i + 1]) for i in range(len(ends))]
        return tuple(np.concatenate([p[j] for p in parts]) for j in range(3))  # type: ignore[return-value]
    pts = polar_offsets(spread + RADIUS_M)
    dist = np.min(np.hypot(pts[:, None, 0] - ends_en[None, :, 0], pts[:, None, 1] - ends_en[None, :, 1]), axis=1)
    keep = dist <= RADIUS_M
    pts, dist = pts[keep], dist[keep]
    return lat0 + pts[:, 1] / k_n, lon0 + pts[:, 0] / max(k_e, 1e-6), dist


def main() -> None:
    from roaring_landmask import RoaringLandmask

    t0 = time.perf_counter()
    mask = RoaringLandmask.new()
    print(f"mask loaded in {time.perf_counter() - t0:.1f} s", flush=True)
    airports = airport_ends(RUNWAYS)
    coastal: dict[str, float] = {}
    pending: list[tuple[str, int, np.ndarray]] = []
    lats: list[np.ndarray] = []
    lons: list[np.ndarray] = []
    n_points = 0

    def flush() -> None:
        if not pending:
            return
        lat = np.clip(np.concatenate(lats), -90.0, 90.0)  # the South Pole station: rings past the pole
        lon = (np.concatenate(lons) + 180.0) % 360.0 - 180.0
        land = np.asarray(mask.contains_many(np.ascontiguousarray(lon), np.ascontiguousarray(lat)), dtype=bool)
        start = 0
        for ident, n, dist in pending:
            sea = ~land[start:start + n]
            start += n
            if sea.any():
                coastal[ident] = round(float(dist[sea].min()) / 1000.0, 1)
        pending.clear()
        lats.clear()
        lons.clear()

    for i, (ident, ends) in enumerate(airports.items()):
        lat, lon, dist = airport_samples(ends)
        pending.append((ident, lat.size, dist))
        lats.append(lat)
        lons.append(lon)
        n_points += lat.size
        if sum(a.size for a in lats) >= BATCH_POINTS:
            flush()
            print(f"{i + 1}/{len(airports)} airports, {len(coastal)} coastal, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)
    flush()
    doc = {
        "about": "airports whose runway ends have the sea within radius_m (GSHHG full via roaring-landmask); "
                 "nearest_sea_km: the nearest sea point sampled to the nearest runway end",
        "dataset": f"roaring-landmask {metadata.version('roaring-landmask')} (GSHHG full resolution + OSM coastlines)",
        "runways": f"{RUNWAYS.name} sha256 {hashlib.sha256(RUNWAYS.read_bytes()).hexdigest()[:16]}",
        "radius_m": RADIUS_M, "ring_m": RING_M, "step_m": STEP_M,
        "airports_checked": len(airports), "points": n_points,
        "coastal": [[k, coastal[k]] for k in sorted(coastal)],
    }
    raw = json.dumps(doc, separators=(",", ":")).encode()
    with gzip.GzipFile(OUT, "wb", mtime=0, compresslevel=9) as fh:
        fh.write(raw)
    print(f"{len(coastal)} of {len(airports)} airports coastal ({n_points} points, "
          f"{time.perf_counter() - t0:.0f} s) -> {OUT} ({OUT.stat().st_size} bytes)")


if __name__ == "__main__":
    sys.exit(main())
