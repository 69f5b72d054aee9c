"""Where the runway data lives, and reading OurAirports' runway table.

One configurable path: ``--data DIR`` on the CLI, else ``$RUNWAY_SITL_DATA``, else the
``shared/data`` folder beside the checkout (``<repo>/../shared/data``), as on the project's
machines and in CI.
"""

from __future__ import annotations

import csv
import functools
import os
from dataclasses import dataclass
from pathlib import Path

from sitl.errors import InputError

PROJECT_ROOT = Path(__file__).resolve().parents[1]
DATA_ENV = "RUNWAY_SITL_DATA"
OURAIRPORTS_FILE = "ourairports-runways.csv"
LARD_FILE = "lard-runways.json"
FT = 0.3048

_override: Path | None = None


def set_data_dir(path: str | os.PathLike | None) -> None:
    """Set the data folder for this process (the CLI's ``--data``)."""
    global _override
    _override = Path(path) if path is not None else None


def data_dir() -> Path:
    """The runway data folder; an InputError naming every place looked at if it is missing."""
    candidates: list[tuple[str, Path]] = []
    if _override is not None:
        candidates.append(("--data", _override))
    elif os.environ.get(DATA_ENV):
        candidates.append((f"${DATA_ENV}", Path(os.environ[DATA_ENV])))
    else:
        for base in (PROJECT_ROOT.parent, Path.cwd().parent):
            path = base / "shared" / "data"
            if all(path != p for _, p in candidates):
                candidates.append(("default", path))
    for _, path in candidates:
        if (path / OURAIRPORTS_FILE).is_file():
            return path
    looked = ", ".join(f"{how} {p}" for how, p in candidates)
    raise InputError(
        "runway data",
        "data path",
        f"no {OURAIRPORTS_FILE} found (looked at {looked}); "
        f"pass --data DIR or set {DATA_ENV} to the folder holding it",
    )


@dataclass(frozen=True)
class RunwayEnd:
    ident: str
    lat_deg: float
    lon_deg: float
    elevation_ft: float | None
    heading_degt: float | None
    displaced_threshold_ft: float


@dataclass(frozen=True)
class RunwayRecord:
    """One row of OurAirports' runways table: a strip with its two ends."""

    airport: str
    length_ft: float | None
    width_ft: float | None
    surface: str
    lighted: bool
    closed: bool
    low: RunwayEnd
    high: RunwayEnd


def _float(text: str) -> float | None:
    text = text.strip()
    return float(text) if text else None


def _end(row: dict[str, str], prefix: str) -> RunwayEnd | None:
    lat = _float(row[f"{prefix}_latitude_deg"])
    lon = _float(row[f"{prefix}_longitude_deg"])
    if lat is None or lon is None:
        return None
    return RunwayEnd(
        ident=row[f"{prefix}_ident"].strip().upper(),
        lat_deg=lat,
        lon_deg=lon,
        elevation_ft=_float(row[f"{prefix}_elevation_ft"]),
        heading_degt=_float(row[f"{prefix}_heading_degT"]),
        displaced_threshold_ft=_float(row[f"{prefix}_displaced_threshold_ft"]) or 0.0,
    )


@functools.lru_cache(maxsize=4)
def _load(path: Path) -> dict[str, tuple[RunwayRecord, ...]]:
    by_airport: dict[str, list[RunwayRecord]] = {}
    with path.open(newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            low, high = _end(row, "le"), _end(row, "he")
            if low is None or high is None:
                continue  # runways without both ends' coordinates cannot be placed
            rec = RunwayRecord(
                airport=row["airport_ident"].strip().upper(),
                length_ft=_float(row["length_ft"]),
                width_ft=_float(row["width_ft"]),
                surface=row["surface"].strip(),
                lighted=row["lighted"].strip() == "1",
                closed=row["closed"].strip() == "1",
                low=low,
                high=high,
            )
            by_airport.setdefault(rec.airport, []).append(rec)
    return {k: tuple(v) for k, v in by_airport.items()}


def airport_runways(icao: str, directory: Path | None = None) -> tuple[RunwayRecord, ...]:
    """All runways with coordinates at an airport (empty if the airport is unknown)."""
    path = (directory or data_dir()) / OURAIRPORTS_FILE
    return _load(path).get(icao.strip().upper(), ())


def normalise_designator(ident: str) -> str:
    """'5' -> '05', '9l' -> '09L': the form OurAirports uses for numbered runways."""
    ident = ident.strip().upper()
    digits = "".join(ch for ch in ident if ch.isdigit())
    suffix = ident[len(digits):] if ident.startswith(digits) else ""
    if digits and len(digits) <= 2 and suffix in ("", "L", "R", "C"):
        return f"{int(digits):02d}{suffix}"
    return ident
