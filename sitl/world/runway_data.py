"""The runway tables: OurAirports' runways (public domain) and, for reference, LARD's corners (MIT).

The product ships its own copy (``sitl/resources/data``, see ``tools/vendor_runway_data.py``):
OurAirports' table as Parquet sorted by airport in small row groups, so looking up one airport
reads one row group (a few ms) instead of parsing 48,000 rows. A different copy can be used with
``--data DIR`` on the CLI or ``$RUNWAY_SITL_DATA``: a folder holding ``ourairports-runways.csv``
as OurAirports publishes it (or our Parquet).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

from sitl.config import paths
from sitl.errors import InputError

DATA_ENV = "RUNWAY_SITL_DATA"
OURAIRPORTS_FILE = "ourairports-runways.csv"
OURAIRPORTS_PARQUET = "ourairports-runways.parquet"
LARD_FILE = "lard-runways.json"
FT = 0.3048
COLUMNS = ("airport_ident", "length_ft", "width_ft", "surface", "lighted", "closed",
           *(f"{e}_{k}" for e in ("le", "he") for k in ("ident", "latitude_deg", "longitude_deg", "elevation_ft",
                                                        "heading_degT", "displaced_threshold_ft")))

_override: Path | None = None


def set_data_dir(path: str | os.PathLike | None) -> None:
    """Use another runway data folder for this process (the CLI's ``--data``); None: the default."""
    global _override
    _override = Path(path) if path is not None else None


def data_dir() -> Path:
    """The runway data folder in use: ``--data``, else ``$RUNWAY_SITL_DATA``, else the packaged copy.
    An InputError names the folder when it holds no runway table."""
    if _override is not None:
        how, path = "--data", _override
    elif os.environ.get(DATA_ENV):
        how, path = f"${DATA_ENV}", Path(os.environ[DATA_ENV])
    else:
        return paths.runway_data_dir()
    if (path / OURAIRPORTS_FILE).is_file() or (path / OURAIRPORTS_PARQUET).is_file():
        return path
    raise InputError(str(path), how, f"no {OURAIRPORTS_FILE} (or {OURAIRPORTS_PARQUET}) in this folder; point "
                     f"{how} at the folder holding OurAirports' runways table, or unset it to use the shipped copy")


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


def _float(text: str | None) -> float | None:
    text = (text or "").strip()
    if not text:
        return None
    try:
        return float(text)
    except ValueError:
        return None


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


def _record(row: dict[str, str]) -> RunwayRecord | None:
    low, high = _end(row, "le"), _end(row, "he")
    if low is None or high is None:
        return None  # runways without both ends' coordinates cannot be placed
    return RunwayRecord(
        airport=row["airport_ident"].strip().upper(),
        length_ft=_float(row["length_ft"]),
        width_ft=_float(row["width_ft"]),
        surface=row["surface"].strip(),
        lighted=row["lighted"].strip() == "1",
        closed=row["closed"].strip() == "1",
        low=low,
        high=high,
    )


def _rows(table) -> list[dict[str, str]]:
    cols = {c: table.column(c).to_pylist() for c in COLUMNS}
    return [{c: (cols[c][i] or "") for c in COLUMNS} for i in range(table.num_rows)]


@functools.lru_cache(maxsize=256)
def _parquet_lookup(path: Path, icao: str) -> tuple[RunwayRecord, ...]:
    import pyarrow.parquet as pq

    f = pq.ParquetFile(path)
    md = f.metadata
    col = md.schema.names.index("airport_ident")
    out: list[RunwayRecord] = []
    for i in range(md.num_row_groups):  # sorted by airport: the statistics say which groups to read
        st = md.row_group(i).column(col).statistics
        if st is None or not st.has_min_max or st.min <= icao <= st.max:
            group = f.read_row_group(i, columns=list(COLUMNS))
            out.extend(r for r in map(_record, _rows(group))
                       if r is not None and r.airport == icao)
    return tuple(out)


@functools.lru_cache(maxsize=4)
def _csv_index(path: Path) -> dict[str, tuple[RunwayRecord, ...]]:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    try:
        table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
            column_types={c: pa.string() for c in COLUMNS}, include_columns=list(COLUMNS),
            strings_can_be_null=False))
    except (pa.ArrowInvalid, KeyError) as exc:
        raise InputError(str(path), "columns", f"not OurAirports' runways table: {str(exc).splitlines()[0]}") \
            from None
    by_airport: dict[str, list[RunwayRecord]] = {}
    for rec in map(_record, _rows(table)):
        if rec is not None:
            by_airport.setdefault(rec.airport, []).append(rec)
    return {k: tuple(v) for k, v in by_airport.items()}


def airport_runways(icao: str, directory: Path | None = None) -> tuple[RunwayRecord, ...]:
    """All runways with both ends' coordinates at an airport (empty if the airport is unknown)."""
    folder = directory or data_dir()
    icao = icao.strip().upper()
    if (folder / OURAIRPORTS_PARQUET).is_file():
        return _parquet_lookup(folder / OURAIRPORTS_PARQUET, icao)
    return _csv_index(folder / OURAIRPORTS_FILE).get(icao, ())


def lard_runways_path() -> Path:
    """The LARD runway corner database (JSON, gzip in the package)."""
    return paths.runway_data_dir() / f"{LARD_FILE}.gz"


def normalise_designator(ident: str) -> str:
    """'5' -> '05', '9l' -> '09L': the form OurAirports uses for numbered runways."""
    ident = ident.strip().upper()
    digits = "".join(ch for ch in ident if ch.isdigit())
    suffix = ident[len(digits):] if ident.startswith(digits) else ""
    if digits and len(digits) <= 2 and suffix in ("", "L", "R", "C"):
        return f"{int(digits):02d}{suffix}"
    return ident
