"""Where the product's own files live, and where it may write caches.

Everything the rig ships (scenarios, sweeps, missions, the aircraft, mesh assets and the runway
tables) is package data under ``sitl/resources/``, found from this package's location, so a
wheel installed anywhere runs the same as a checkout. Nothing here is relative to the working
directory or to a checkout. Caches go to the user's cache directory (platformdirs:
``~/.cache/runway-sitl`` on Linux), or to ``$RUNWAY_SITL_CACHE`` when set.
"""

from __future__ import annotations

import os
from pathlib import Path

RESOURCES = Path(__file__).resolve().parents[1] / "resources"
CACHE_ENV = "RUNWAY_SITL_CACHE"


def resources_dir() -> Path:
    return RESOURCES


def scenarios_dir() -> Path:
    return RESOURCES / "scenarios"


def sweeps_dir() -> Path:
    return RESOURCES / "scenarios" / "sweeps"


def missions_dir() -> Path:
    return RESOURCES / "missions"


def aircraft_dir() -> Path:
    """Holds ``<model>/<model>.xml`` (JSBSim's aircraft layout)."""
    return RESOURCES / "aircraft"


def runway_data_dir() -> Path:
    """The vendored runway tables (OurAirports as Parquet, LARD; credits in the README)."""
    return RESOURCES / "data"


def cache_dir(*parts: str) -> Path:
    """The rig's cache folder (not created here): ``$RUNWAY_SITL_CACHE`` or the user cache dir."""
    root = os.environ.get(CACHE_ENV)
    if not root:
        import platformdirs  # only when a cache is used: it costs an import at start-up otherwise

        root = platformdirs.user_cache_dir("runway-sitl", appauthor=False)
    return Path(root).joinpath(*parts)


def shipped(name: str | os.PathLike, folder: Path, suffix: str) -> Path | None:
    """The shipped file a bare name stands for (``default`` or ``default.yaml`` in ``folder``), else None."""
    p = Path(name)
    if len(p.parts) != 1 or p.suffix not in ("", suffix):
        return None
    candidate = folder / f"{p.stem}{suffix}"
    return candidate if candidate.is_file() else None


def resolve_relative(path: str, beside: Path) -> Path:
    """A path named inside a scenario or sweep file: absolute; else beside that file; else, for a
    file the product ships (``../missions/x.waypoints``, ``missions/x.waypoints``), the packaged copy.
    The working directory is never consulted: a scenario means the same wherever it is run from."""
    p = Path(path)
    if p.is_absolute():
        return p
    local = beside.parent / p
    if local.exists():
        return local
    parts = [q for q in p.parts if q not in ("..", ".")]
    packaged = RESOURCES.joinpath(*parts) if parts else None
    if packaged is not None and packaged.exists():
        return packaged
    return local
