"""Where the sea is: an offline land/sea mask from GSHHG's full-resolution shorelines.

The mask is ``roaring-landmask`` (PyPI, MIT; its data, GSHHG full resolution with OpenStreetMap
coastlines, ships inside the wheel, so nothing is downloaded at run time). It answers "land or
ocean" per point; lakes count as land (GSHHG level 1 only), so inland water is not drawn.

Why this one and not a 1 km grid (``global-land-mask``, GLOBE 30"): on the final approach at
1-5 km a camera sees the shore to a few tens of metres, and 1 km cells put it in the wrong place.
Measured on the runway data (``docs/g1b.md``): the 1 km mask puts the thresholds of TNCM 10 and
EGNS 26 in the sea and has KSFO 28R's approach over land for its first 500 m over the bay; GSHHG
full has all of them right. The cost: building the mask takes about 9 s once per process (the
tree is unpacked from the library), and ~3 us a point. So the answer for a grid is kept in the
rig's cache folder (``sea/``, keyed by the grid's exact coordinates and the dataset's version):
the next run over the same ground, and every worker of a sweep, reads a file instead.
"""

from __future__ import annotations

import functools
import hashlib
import os
from importlib import metadata

import numpy as np

from sitl.config import paths


@functools.lru_cache(maxsize=1)
def _landmask():  # -> roaring_landmask.RoaringLandmask
    from roaring_landmask import RoaringLandmask

    return RoaringLandmask.new()


def sea_mask(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """True where a WGS84 point is in the sea (same shape as the inputs)."""
    lat = np.asarray(lat_deg, dtype=np.float64)
    lon = np.asarray(lon_deg, dtype=np.float64)
    lon = (lon + 180.0) % 360.0 - 180.0
    land = _landmask().contains_many(np.ascontiguousarray(lon.ravel()), np.ascontiguousarray(lat.ravel()))
    return ~np.asarray(land, dtype=bool).reshape(lat.shape)


def sea_mask_cached(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """:func:`sea_mask`, answered from the cache folder when these exact points were asked before."""
    lat = np.ascontiguousarray(lat_deg, dtype=np.float64)
    lon = np.ascontiguousarray(lon_deg, dtype=np.float64)
    digest = hashlib.sha256()
    digest.update(f"roaring-landmask {metadata.version('roaring-landmask')} {lat.shape}".encode())
    digest.update(lat.tobytes())
    digest.update(lon.tobytes())
    path = paths.cache_dir("sea") / f"{digest.hexdigest()[:32]}.npy"
    try:
        packed = np.load(path, allow_pickle=False)
        return np.unpackbits(packed, count=lat.size).astype(bool).reshape(lat.shape)
    except (OSError, ValueError):
        pass  # not cached yet (or unreadable): ask the dataset
    sea = sea_mask(lat, lon)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.save(fh, np.packbits(sea.ravel()), allow_pickle=False)
        os.replace(tmp, path)  # whole or not at all: parallel workers may write the same file
    except OSError:
        pass  # a read-only cache only costs the next run the lookup
    return sea
