"""runway-sitl: a headless software-in-the-loop rig for vision-based autonomous landing of
fixed-wing UAVs. The Python API is :mod:`sitl.api`; its names are importable from here
(``sitl.prepare``, ``sitl.run``, ``sitl.run_sweep``, ``sitl.build_report``, ...), loaded on first use
so that ``import sitl`` and the CLI start quickly."""

from __future__ import annotations

from typing import Any

__version__ = "0.2.0"
_API = ("Prepared", "RunOptions", "RunResult", "Scenario", "build_report", "fly", "load_result", "load_scenario",
        "prepare", "run", "run_sweep", "shipped_scenarios")


def __getattr__(name: str) -> Any:
    if name in _API:
        from sitl import api

        return getattr(api, name)
    raise AttributeError(f"module 'sitl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
