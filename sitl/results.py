"""Writing a run's folder atomically: everything is staged in a temporary sibling folder and moved
into place at the end, ``result.json`` last, so a failed or killed run leaves no half-written
result (at worst a stale ``.staging-*`` folder beside the output, which the next run removes).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

RESULT_FILE = "result.json"


def table_from_columns(columns: dict[str, list]) -> pa.Table:
    return pa.table({k: pa.array(v) for k, v in columns.items()})


def write_parquet(table: pa.Table, path: Path) -> None:
    # No statistics and a fixed writer: the same table gives the same bytes, run after run.
    pq.write_table(table, path, compression="zstd", write_statistics=False)


def write_csv(table: pa.Table, path: Path) -> None:
    pacsv.write_csv(table, path)


def dumps_json(obj: object) -> str:
    return json.dumps(obj, indent=2, sort_keys=False, allow_nan=False, default=_json_default) + "\n"


def _json_default(value: object) -> object:
    if hasattr(value, "item"):
        return value.item()  # numpy scalars
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def atomic_write_text(path: Path, text: str) -> None:
    """One file, atomically (temp file in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_run_folder(out_dir: Path, writers: dict[str, Callable[[Path], None]], result: dict) -> None:
    """Stage every file (``writers`` maps a file name to a function writing it), then move them
    into ``out_dir``, the result last."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.parent.glob(f".staging-{out_dir.name}-*"):
        shutil.rmtree(stale, ignore_errors=True)
    staging = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".staging-{out_dir.name}-"))
    try:
        for name, write in writers.items():
            write(staging / name)
        (staging / RESULT_FILE).write_text(dumps_json(result), encoding="utf-8")
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / RESULT_FILE).unlink(missing_ok=True)  # an old result must not describe new files
        for name in writers:
            os.replace(staging / name, out_dir / name)
        os.replace(staging / RESULT_FILE, out_dir / RESULT_FILE)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
