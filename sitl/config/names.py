"""Names users give (a scenario's or sweep's ``name``) turned into safe file names: a name is
never a path, so nothing is written outside the output folder asked for."""

from __future__ import annotations

import re
from pathlib import Path

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(name: str, fallback: str = "unnamed") -> str:
    """Letters, digits, '.', '_' and '-' only; no leading dot; at most 100 characters."""
    s = _UNSAFE.sub("_", str(name)).strip("._-")[:100]
    return s or fallback


def default_run_dir(name: str, live: bool = False) -> Path:
    """Where a run writes without ``--out``: ``runs/<safe name>`` (``-live`` for real-time runs)."""
    return Path("runs") / (safe_name(name) + ("-live" if live else ""))


def default_sweep_dir(name: str) -> Path:
    """Where a sweep writes without ``--out``: ``runs/sweeps/<safe name>``."""
    return Path("runs") / "sweeps" / safe_name(name)
