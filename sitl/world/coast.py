"""Which airports have the sea near them: the shipped coast table (``scene.water: auto``).

The table (``sitl/resources/data/coast-sea-12km.json.gz``, written by ``tools/vendor_coast_table.py``,
``make vendor-coast``) lists every airport of the vendored OurAirports runway table whose runway
ends have the sea (GSHHG full resolution, the mask ``sitl.world.water`` draws) within 12 km, the
default ``scene.terrain_radius_m``, with the nearest sea point's distance in km. Reading it costs
a few milliseconds, where asking the mask itself costs 9-16 s to load it once per process: so
``auto`` can decide for a flat scene whether there is sea to draw without paying that at an
inland airport.
"""

from __future__ import annotations

import functools
import gzip
import json
from dataclasses import dataclass
from pathlib import Path

from sitl.config import paths

COAST_FILE = "coast-sea-12km.json.gz"


@dataclass(frozen=True)
class CoastTable:
    radius_m: float  # the table knows about sea within this distance of an airport's runway ends
    nearest_sea_km: dict[str, float]  # coastal airports only
    airports_checked: int
    dataset: str


def coast_table_path() -> Path:
    return paths.runway_data_dir() / COAST_FILE


@functools.lru_cache(maxsize=1)
def coast_table() -> CoastTable:
    """The shipped table (read once per process)."""
    with gzip.open(coast_table_path(), "rt", encoding="utf-8") as fh:
        doc = json.load(fh)
    return CoastTable(float(doc["radius_m"]), {str(k): float(v) for k, v in doc["coastal"]},
                      int(doc["airports_checked"]), str(doc["dataset"]))


def nearest_sea_km(icao: str) -> float | None:
    """Distance (km, one decimal) from the airport's nearest runway end to the nearest sea, when
    it is within the table's radius; None for an inland airport (or one the table does not hold)."""
    return coast_table().nearest_sea_km.get(icao.strip().upper())
