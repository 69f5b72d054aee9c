"""The rig's table and JSON formats: Parquet (zstd, no statistics: the same table gives the same
bytes run after run), CSV, and JSON without NaN."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def table_from_columns(columns: dict[str, list]):  # -> pyarrow.Table (imported only when tables are written)
    import pyarrow as pa

    return pa.table({k: pa.array(v) for k, v in columns.items()})


def write_parquet(table, path: Path) -> None:
    import pyarrow.parquet as pq

    pq.write_table(table, path, compression="zstd", write_statistics=False)


def write_csv(table, path: Path) -> None:
    import pyarrow.csv as pacsv

    pacsv.write_csv(table, path)


def dumps_json(obj: object) -> str:
    return json.dumps(obj, indent=2, sort_keys=False, allow_nan=False, default=_json_default) + "\n"


def _json_default(value: object) -> object:
    if hasattr(value, "item"):
        return value.item()  # numpy scalars
    if hasattr(value, "model_dump"):
        return value.model_dump(mode="json")
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj
