"""Running a sweep (:mod:`sitl.config.sweepfile`) as a batch on a local process pool or a dask cluster.

Each run writes the same run folder as ``runway-sitl run`` (``runs/<run_id>/``, its
``result.json`` carrying a ``sweep`` block: the run id, the overrides, the case, the wall time,
the inputs' digest), atomically as it finishes, so a sweep can be killed and resumed: finished
runs are skipped. A finished run is one whose overrides *and* inputs are the same: the inputs'
digest (:func:`inputs_digest`) covers the resolved scenario (the base file with the overrides)
and the bytes of every file it names, so editing the base scenario, a mission, a forest model or
an elevation model reruns the runs it changes instead of keeping stale results. (The rig's own
code is not in it: after changing the code, sweep into a fresh ``--out``.) A run
that raises, or whose worker process dies, is recorded with its error and the sweep goes on. At
the end the results are one table (Parquet and CSV), a JSON summary, and JUnit XML with one test
case per run.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal
from xml.sax.saxutils import escape, quoteattr

from sitl.config.sweepfile import RunSpec, Sweep
from sitl.errors import InputError
from sitl.output.atomic import atomic_write
from sitl.output.tables import dumps_json, finite, table_from_columns, write_csv, write_parquet
from sitl.sim.result import ErrorInfo, ErrorResult, SweepInfo

# One run ---------------------------------------------------------------------------------------


def one_thread_per_worker() -> None:
    """A sweep's parallelism is its workers, so each worker's renderer runs single-threaded
    (llvmpipe reads LP_NUM_THREADS when the process's EGL context is created; set it yourself to
    override). OpenCV's and numba's thread counts are left alone: changing them in a forked child
    of a process whose thread pools are running deadlocks the child (seen in CI)."""
    os.environ.setdefault("LP_NUM_THREADS", "1")


def _die_with_parent() -> None:
    """A worker ends when the sweep's process does (Linux: a parent-death signal), so a killed
    sweep leaves no worker behind."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        PR_SET_PDEATHSIG = 1  # noqa: N806 - the kernel's name
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass  # not Linux: the pool's own shutdown still ends idle workers


def _worker_init() -> None:
    one_thread_per_worker()
    _die_with_parent()


def run_one(base: str, overrides: dict[str, Any], out_dir: str, info: dict[str, Any], overlay: bool = False) -> dict:
    """Fly one run of a sweep and write its folder. Never raises for a failed run: the error is the
    result. Runs in a worker process (local pool or dask); returns the result document."""
    from sitl.runs import RunCrashed, RunOptions, run_to_folder
    from sitl.world.setup import prepare

    if multiprocessing.parent_process() is not None:  # a pool or dask worker, not the caller's process
        one_thread_per_worker()
    sweep = SweepInfo(**info)
    t0 = time.perf_counter()
    try:
        prep = prepare(base, overrides)
        result = run_to_folder(prep, out_dir, RunOptions(overlay=overlay, handle_signals=False), sweep=sweep)
        return result.to_dict()
    except RunCrashed as exc:  # its folder holds run.log and the error result
        doc = json.loads((Path(out_dir) / "result.json").read_text()) if (Path(out_dir) / "result.json").is_file() \
            else _error_doc(sweep, "internal", str(exc), time.perf_counter() - t0)
        return doc
    except InputError as exc:
        return _write_error(out_dir, sweep, "input", exc.one_line(), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - anything else is the run's failure, not the sweep's
        return _write_error(out_dir, sweep, "internal", f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)


def _error_doc(sweep: SweepInfo, kind: str, message: str, wall_s: float | None) -> dict:
    err = ErrorResult(error=ErrorInfo(kind=kind, message=message),  # type: ignore[arg-type]
                      sweep=sweep.model_copy(update={"wall_s": None if wall_s is None else round(wall_s, 3)}))
    return err.to_dict()


def _write_error(out_dir: str | Path, sweep: SweepInfo, kind: str, message: str, wall_s: float | None) -> dict:
    doc = _error_doc(sweep, kind, message, wall_s)
    atomic_write(Path(out_dir) / "result.json", dumps_json(finite(doc)))
    return doc


# The batch -------------------------------------------------------------------------------------


@dataclass
class Progress:
    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0
    running: int = 0


def inputs_digest(base: str | Path, overrides: dict[str, Any], _files: dict[Path, str] | None = None) -> str:
    """A digest of what a run reads: the resolved scenario (``base`` with ``overrides``, validated)
    and the bytes of the files it names (mission, ``vision.sf_model``, ``scene.elevation``,
    ``scene.imagery``, ``scene.assets``). A scenario that does not load digests as its error, so
    the run goes ahead and records it. ``_files``: digests of files already read (one sweep's runs
    share them)."""
    from sitl.config.scenario import load_scenario, resolve_scenario_path
    from sitl.world.model import scenario_relative

    files = {} if _files is None else _files
    try:
        sc = load_scenario(base, overrides)
        source = resolve_scenario_path(base)
    except InputError as exc:
        return "unloadable:" + hashlib.sha1(exc.one_line().encode()).hexdigest()[:16]
    h = hashlib.sha1(sc.model_dump_json().encode())
    named = [sc.mission, sc.vision.sf_model, sc.scene.elevation, sc.scene.imagery, *(a.path for a in sc.scene.assets)]
    for name in named:
        if not name:
            continue
        path = scenario_relative(name, source)
        if path not in files:
            files[path] = _file_digest(path)
        h.update(f"|{name}|{files[path]}".encode())
    return h.hexdigest()[:16]


def _file_digest(path: Path) -> str:
    try:
        with open(path, "rb") as f:
            return hashlib.file_digest(f, "sha1").hexdigest()
    except OSError:
        return "missing"


def _finished(run_dir: Path, overrides: dict[str, Any], retry_errors: bool = False, inputs: str | None = None) -> bool:
    """A run already done with these overrides and ``inputs`` (:func:`inputs_digest`; a result that
    does not record its inputs is not taken as done), an errored one only when errors are not retried;
    a run whose worker died is always run again."""
    p = run_dir / "result.json"
    if not p.is_file():
        return False
    try:
        doc = json.loads(p.read_text())
        rec = doc.get("sweep") or {}
        same = rec.get("overrides") == json.loads(json.dumps(finite(overrides), default=str))
        same = same and (inputs is None or rec.get("inputs") == inputs)
    except (ValueError, KeyError, AttributeError):
        return False
    if not same:
        return False
    if doc.get("outcome") == "error":
        died = "worker process died" in ((doc.get("error") or {}).get("message") or "")
        return not (retry_errors or died)
    return True


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    workers: int = 1,
    executor: Literal["local", "dask"] = "local",
    scheduler: str | None = None,
    on_progress=None,  # noqa: ANN001 - called with a Progress
    retry_errors: bool = False,
    overlay: bool = False,
) -> dict:
    """Run every missing run of the sweep, then write the tables. Returns the summary."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("--out", str(out_dir), "exists and is not a folder")
    try:
        (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", str(out_dir), f"cannot be written: {exc.strerror or exc}") from None
    files: dict[Path, str] = {}
    inputs = {r.run_id: inputs_digest(sweep.base, r.overrides, files) for r in sweep.runs}
    to_run = [r for r in sweep.runs
              if not _finished(out_dir / "runs" / r.run_id, r.overrides, retry_errors, inputs[r.run_id])]
    prog = Progress(total=len(sweep.runs), skipped=len(sweep.runs) - len(to_run))
    t0 = time.perf_counter()
    if executor == "dask":
        _run_dask(sweep, to_run, out_dir, scheduler, prog, on_progress, overlay, inputs)
    else:
        _run_local(sweep, to_run, out_dir, workers, prog, on_progress, overlay, inputs)
    summary = write_tables(sweep, out_dir)
    summary["wall_s"] = round(time.perf_counter() - t0, 3)
    summary["ran"] = len(to_run)
    summary["skipped"] = prog.skipped
    atomic_write(out_dir / "summary.json", dumps_json(summary))
    return summary


def _note(prog: Progress, record: dict, on_progress) -> None:
    prog.done += 1
    if record.get("outcome") == "error":
        prog.failed += 1
    if on_progress:
        on_progress(prog)


def _run_local(sweep: Sweep, to_run: list[RunSpec], out_dir: Path, workers: int, prog: Progress, on_progress,  # noqa: ANN001
               overlay: bool, inputs: dict[str, str] | None = None) -> None:
    """A process pool. When a worker dies, every run in flight is a suspect: suspects then run
    alone, one pool each, so the run that kills its worker is the one recorded as crashed."""
    pending = list(to_run)
    suspects: list[RunSpec] = []
    while pending or suspects:
        alone = bool(suspects)
        batch = [suspects.pop(0)] if alone else pending
        n = 1 if alone else max(1, workers)
        with ProcessPoolExecutor(max_workers=n, initializer=_worker_init) as pool:
            futures: dict[Future, RunSpec] = {}
            broken = False
            while (batch or futures) and not broken:
                while batch and len(futures) < n * 2:
                    r = batch.pop(0)
                    futures[pool.submit(run_one, *_run_args(sweep, r, out_dir, overlay, inputs))] = r
                prog.running = min(len(futures), n)
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for f in done:
                    r = futures.pop(f)
                    try:
                        record = f.result()
                    except BrokenProcessPool:
                        if alone:
                            record = _crashed(r, out_dir, "worker process died (crashed)", inputs)
                            _note(prog, record, on_progress)
                        else:
                            suspects.append(r)
                        broken = True
                        continue
                    except Exception as exc:  # noqa: BLE001 - anything else is also the run's failure
                        record = _crashed(r, out_dir, f"{type(exc).__name__}: {exc}", inputs)
                    _note(prog, record, on_progress)
            if broken and not alone:
                suspects.extend(futures.values())  # in flight when the pool broke
        if not alone:
            pending = batch
    prog.running = 0


def _run_args(sweep: Sweep, r: RunSpec, out_dir: Path, overlay: bool, inputs: dict[str, str] | None = None) -> tuple:
    info = {"sweep": sweep.name, "run_id": r.run_id, "overrides": finite(r.overrides), "case": _case_record(r),
            "inputs": (inputs or {}).get(r.run_id)}
    return (str(sweep.base), r.overrides, str(out_dir / "runs" / r.run_id), info, overlay)


def _case_record(r: RunSpec) -> dict[str, str] | None:
    return {"name": r.case, "group": r.case_group or r.case} if r.case else None


def _crashed(r: RunSpec, out_dir: Path, why: str, inputs: dict[str, str] | None = None) -> dict:
    info = SweepInfo(sweep="", run_id=r.run_id, overrides=finite(r.overrides), case=_case_record(r),
                     inputs=(inputs or {}).get(r.run_id))
    return _write_error(out_dir / "runs" / r.run_id, info, "internal", why, None)


def _run_dask(sweep: Sweep, to_run: list[RunSpec], out_dir: Path, scheduler: str | None, prog: Progress,  # noqa: ANN001
              on_progress, overlay: bool, inputs: dict[str, str] | None = None) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise InputError("--executor", "dask", "needs the cluster extra: pip install 'runway-sitl[cluster]'") from None

    if not scheduler:
        raise InputError("--scheduler", "", "the dask executor needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    with Client(scheduler) as client:
        futures = {client.submit(run_one, *_run_args(sweep, r, out_dir, overlay, inputs), pure=False,
                                 key=f"run-{sweep.name}-{r.run_id}"): r for r in to_run}
        for f in as_completed(futures):
            r = futures[f]
            try:
                record = f.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker is the run's failure
                record = _crashed(r, out_dir, f"{type(exc).__name__}: {exc}", inputs)
            _note(prog, record, on_progress)


# Tables ----------------------------------------------------------------------------------------

ROW_FIELDS = (
    ("outcome", lambda r: r.get("outcome")),
    ("passed", lambda r: bool(r.get("passed"))),
    ("error", lambda r: (r.get("error") or {}).get("message", "") if isinstance(r.get("error"), dict)
     else (r.get("error") or "")),
    ("error_kind", lambda r: (r.get("error") or {}).get("kind", "") if isinstance(r.get("error"), dict) else ""),
    ("touchdown_along_m", lambda r: (r.get("touchdown") or {}).get("along_track_m")),
    ("touchdown_cross_m", lambda r: (r.get("touchdown") or {}).get("cross_track_m")),
    ("sink_rate_m_s", lambda r: (r.get("touchdown") or {}).get("sink_rate_m_s")),
    ("glide_deviation_deg_rms", lambda r: (r.get("glideslope") or {}).get("deviation_deg_rms")),
    ("go_around_height_m", lambda r: (r.get("go_around") or {}).get("height_m")),
    ("sim_time_s", lambda r: r.get("sim_time_s")),
)


def collect(sweep: Sweep, out_dir: Path) -> list[dict]:
    rows = []
    for r in sweep.runs:
        p = out_dir / "runs" / r.run_id / "result.json"
        record = json.loads(p.read_text()) if p.is_file() else {"outcome": "missing"}
        row = {"run_id": r.run_id}
        if sweep.has_cases:
            row["case"], row["case_group"] = r.case, r.case_group
        for axis in sweep.axes:
            row[axis] = r.overrides.get(axis)
        for name, get in ROW_FIELDS:
            row[name] = get(record)
        row["wall_s"] = (record.get("sweep") or {}).get("wall_s")
        row["_criteria"] = record.get("criteria", [])
        rows.append(row)
    return rows


def write_tables(sweep: Sweep, out_dir: Path) -> dict:
    rows = collect(sweep, out_dir)
    columns: dict[str, list] = {}
    for row in rows:
        for k, v in row.items():
            if k != "_criteria":
                columns.setdefault(k, []).append(v if not isinstance(v, dict | list) else json.dumps(v))
    # Mixed-type axis values (e.g. 4 and 4.5) become strings so the table has one type a column.
    for k, vs in columns.items():
        kinds = {type(v) for v in vs if v is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:
            columns[k] = [None if v is None else str(v) for v in vs]
    table = table_from_columns(columns)
    atomic_write(out_dir / "results.parquet", lambda p: write_parquet(table, p))
    atomic_write(out_dir / "results.csv", lambda p: write_csv(table, p))
    atomic_write(out_dir / "junit.xml", junit_xml(sweep, rows))
    outcomes: dict[str, int] = {}
    for row in rows:
        outcomes[row["outcome"]] = outcomes.get(row["outcome"], 0) + 1
    return {
        "sweep": sweep.name, "runs": len(rows), "passed": sum(1 for r in rows if r["passed"]),
        "failed_criteria": sum(1 for r in rows if not r["passed"] and r["outcome"] not in ("error", "missing")),
        "errors": outcomes.get("error", 0),
        "internal_errors": sum(1 for r in rows if r["outcome"] == "error" and r["error_kind"] != "input"),
        "outcomes": outcomes,
    }


def junit_xml(sweep: Sweep, rows: list[dict]) -> str:
    """JUnit XML: one test case per run, failures listing the criteria that did not hold."""
    failures = sum(1 for r in rows if not r["passed"] and r["outcome"] != "error")
    errors = sum(1 for r in rows if r["outcome"] in ("error", "missing"))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<testsuite name={quoteattr(sweep.name)} tests="{len(rows)}" failures="{failures}" errors="{errors}">']
    for row in rows:
        label = ", ".join(([f"case={row['case']}"] if row.get("case") else []) + [f"{a}={row[a]}" for a in sweep.axes])
        t = row.get("wall_s") or 0.0
        lines.append(f'  <testcase classname={quoteattr(sweep.name)} name={quoteattr(row["run_id"] + " " + label)} '
                     f'time="{t:.3f}">')
        if row["outcome"] in ("error", "missing"):
            lines.append(f'    <error message={quoteattr(str(row.get("error") or row["outcome"]))}/>')
        elif not row["passed"]:
            failed = [c for c in row["_criteria"] if not c["passed"]]
            msg = "; ".join(f"{c['name']}: {c['actual']} (expected {c['expected']})" for c in failed) or "failed"
            lines.append(f"    <failure message={quoteattr(msg)}>{escape(msg)}</failure>")
        lines.append("  </testcase>")
    lines.append("</testsuite>")
    return "\n".join(lines) + "\n"
