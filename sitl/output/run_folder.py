"""A run's output folder, written as one: the one writer of ``run``, the sweeps' runs, ``vision``
and ``onboard``.

Files are staged in a hidden sibling of the output folder while the run goes on (so an output
folder that cannot be written is found before the flight, not after it) and moved into place
together at :meth:`RunFolder.publish`, the result document last: a reader that sees
``result.json`` sees a complete folder, and a failed or killed run leaves the previous result
whole. Files of the rig's from an earlier run that this run did not write are removed, so a
folder never mixes two runs.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sitl.errors import InputError
from sitl.output.atomic import remove_stale
from sitl.output.tables import dumps_json, finite, table_from_columns, write_csv, write_parquet

RESULT_FILE = "result.json"
LOG_FILE = "run.log"
# Every file a run folder of the rig's may hold (a folder never mixes two runs' files).
RUN_FILES = ("result.json", "summary.json", "scenario.yaml", "mission.waypoints", "trajectory.parquet",
             "trajectory.csv", "truth.parquet", "detections.parquet", "detections.csv", "telemetry.tlog",
             "camera.mp4", "overlay.mp4", "report.html", "frame_times.csv", "run.log")


class RunFolder:
    """``with RunFolder(out) as folder: ... folder.publish(result)``; leaving the block without
    publishing discards what was staged."""

    def __init__(self, out_dir: str | os.PathLike, option: str = "--out") -> None:
        self.out_dir = Path(out_dir)
        self.published = False
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise InputError(option, str(self.out_dir), "exists and is not a folder")
        try:
            self.out_dir.parent.mkdir(parents=True, exist_ok=True)
            remove_stale(self.out_dir.parent)
            self.staging = Path(tempfile.mkdtemp(dir=self.out_dir.parent,
                                                 prefix=f".{self.out_dir.name}.tmp-{os.getpid()}-"))
        except OSError as exc:
            raise InputError(option, str(self.out_dir), f"cannot be written: {exc.strerror or exc}") from None
        if self.out_dir.is_dir() and not os.access(self.out_dir, os.W_OK | os.X_OK):
            self.discard()
            raise InputError(option, str(self.out_dir), "cannot be written: permission denied")

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.published:
            self.discard()

    # staging --------------------------------------------------------------------------------
    def path(self, name: str) -> Path:
        """Where to write ``name`` now (inside the staging folder)."""
        return self.staging / name

    def write_text(self, name: str, text: str) -> Path:
        p = self.path(name)
        p.write_text(text, encoding="utf-8")
        return p

    def write_json(self, name: str, doc: Any) -> Path:
        return self.write_text(name, dumps_json(finite(doc)))

    def write_table(self, name: str, columns_or_table: Any, csv_name: str | None = None) -> Path:
        """A table (a pyarrow Table, or a dict of columns) as Parquet, and as CSV too with ``csv_name``."""
        table = table_from_columns(columns_or_table) if isinstance(columns_or_table, dict) else columns_or_table
        write_parquet(table, self.path(name))
        if csv_name:
            write_csv(table, self.path(csv_name))
        return self.path(name)

    def write_with(self, name: str, write: Callable[[Path], None]) -> Path:
        write(self.path(name))
        return self.path(name)

    def staged(self) -> list[str]:
        return sorted(p.name for p in self.staging.iterdir()) if self.staging.is_dir() else []

    # the end ----------------------------------------------------------------------------------
    def publish(self, result: Any, result_name: str = RESULT_FILE) -> Path:
        """Write the result document (a model with ``to_dict()``, or a dict) and move every staged
        file into the output folder, the result last. Returns the output folder."""
        doc = result.to_dict() if hasattr(result, "to_dict") else result
        self.write_json(result_name, doc)
        names = [n for n in self.staged() if n != result_name]
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            (self.out_dir / result_name).unlink(missing_ok=True)  # an old result must not describe new files
            for old in RUN_FILES:
                if old not in names and old != result_name:
                    (self.out_dir / old).unlink(missing_ok=True)
            for name in names:
                target = self.out_dir / name
                if target.is_dir():
                    shutil.rmtree(target)
                os.replace(self.staging / name, target)
            os.replace(self.staging / result_name, self.out_dir / result_name)
        except OSError as exc:
            raise InputError("--out", str(self.out_dir), f"cannot be written: {exc.strerror or exc}") from None
        self.published = True
        self.discard()
        return self.out_dir

    def discard(self) -> None:
        shutil.rmtree(self.staging, ignore_errors=True)
