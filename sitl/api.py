"""The rig's Python API: what the CLI does, as functions.

    import sitl

    prep = sitl.prepare("default", {"camera.width_px": 320, "camera.height_px": 180})
    result = sitl.run(prep, "runs/demo")          # a RunResult; the run folder is written
    print(result.outcome, result.decision, result.passed)

    summary = sitl.run_sweep("glideslope-wind", "runs/sweeps/gw", workers=2)
    page = sitl.build_report("runs/sweeps/gw", "runs/sweeps/gw/report")

Scenarios and sweeps are files or the names of shipped ones; overrides are dotted keys, as the
CLI's ``--set``. Bad input raises :class:`sitl.errors.InputError` (file, field, what was
expected); a failure of the rig inside a run raises :class:`sitl.runs.RunCrashed` (its traceback
in the run folder's ``run.log``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from sitl.config.scenario import Scenario, load_scenario
from sitl.runs import RunOptions, run_to_folder
from sitl.sim.result import RunResult, load_result
from sitl.world.setup import Prepared, prepare

__all__ = ["Prepared", "RunOptions", "RunResult", "Scenario", "build_report", "fly", "load_result", "load_scenario",
           "prepare", "run", "run_sweep", "shipped_scenarios"]


def run(scenario: str | Path | Prepared, out_dir: str | Path | None = None, overrides: dict[str, Any] | None = None,
        *, camera_video: bool = False, overlay: bool = True, report: bool = True, csv: bool = False) -> RunResult:
    """Fly a scenario (a file, a shipped name, or a :func:`prepare`-d one) and write its run folder
    to ``out_dir`` (default ``runs/<scenario name>``). Returns its result."""
    from sitl.config.names import default_run_dir

    prep = scenario if isinstance(scenario, Prepared) else prepare(scenario, overrides)
    if isinstance(scenario, Prepared) and overrides:
        raise ValueError("give overrides to prepare(), not with a prepared scenario")
    out = Path(out_dir) if out_dir is not None else default_run_dir(prep.scenario.name)
    opts = RunOptions(camera_video=camera_video, overlay=overlay, report=report, csv=csv, handle_signals=False)
    return run_to_folder(prep, out, opts)


def fly(scenario: str | Path | Prepared, overrides: dict[str, Any] | None = None) -> RunResult:
    """Fly a scenario without writing anything (for notebooks and tests); its result."""
    from sitl.sim.closed_loop import fly as _fly

    prep = scenario if isinstance(scenario, Prepared) else prepare(scenario, overrides)
    result = _fly(prep).result
    assert result is not None
    return result


def run_sweep(sweep: str | Path, out_dir: str | Path | None = None, workers: int = 1,
              executor: Literal["local", "dask"] = "local", scheduler: str | None = None) -> dict[str, Any]:
    """Run a sweep file (or a shipped sweep's name) into ``out_dir`` (default
    ``runs/sweeps/<name>``); finished runs there are kept. Returns the summary (runs, passed,
    failed_criteria, errors, internal_errors, outcomes, wall_s)."""
    from sitl.config.names import default_sweep_dir
    from sitl.config.sweepfile import load_sweep
    from sitl.evaluation.sweep import run_sweep as _run_sweep

    s = load_sweep(sweep)
    out = Path(out_dir) if out_dir is not None else default_sweep_dir(s.name)
    return _run_sweep(s, out, workers=workers, executor=executor, scheduler=scheduler)


def build_report(results: str | Path, out_dir: str | Path | None = None) -> Path:
    """The HTML report (and metrics.json, tables.md) of a sweep folder or a run folder; the page's path."""
    from sitl.evaluation.report import build_report as _build

    return _build(results, Path(out_dir) if out_dir is not None else Path(results) / "report")


def shipped_scenarios() -> list[tuple[str, str]]:
    """(name, description) of every scenario shipped with the package."""
    from sitl.config.scenario import shipped_scenarios as _shipped

    return _shipped()
