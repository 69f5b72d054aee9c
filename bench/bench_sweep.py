"""Sweep throughput in runs per minute with 1 and 2 local workers, and the scaling efficiency
(goal >= 85 % with 2 workers):

* flight only: a 200-run sweep of the default approach (glideslope x crosswind x seed), with 1
  and 2 workers, then the same sweep on a dask LocalCluster of 2 single-threaded workers, whose
  results must be identical to the local pool's; then a kill-and-resume check: the sweep is
  started as a ``runway-sitl sweep`` process, killed halfway, and resumed;
* with the camera and vision on: 640x480 and 1280x720 (10 frames/s, an 800 m approach), 4 runs,
  with 1 and 2 workers.

Each worker runs single-threaded (``sitl.evaluation.sweep.one_thread_per_worker``), so 1 worker uses one
core and 2 workers two.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

from bench.common import Figure
from sitl.evaluation.sweep import load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]

FLIGHT = """
name: bench-flight
base: {base}
mode: grid
fixed:
  approach.start_distance_m: 1500
axes:
  approach.glideslope_deg: [4, 5, 6, 7, 8, 9, 10, 6.5, 7.5, 8.5]
  wind.crosswind_kt: [0, 5, 10, 15, 20]
  seed: [1, 2, 3, 4]
"""

CAMERA = """
name: bench-camera-{w}x{h}
base: {base}
mode: grid
fixed:
  approach.start_distance_m: 800
  vision.enabled: true
  vision.start_distance_m: 800
  camera.width_px: {w}
  camera.height_px: {h}
  camera.fps: 10
axes:
  approach.glideslope_deg: [5, 6, 7, 8]
"""


def _timed(sweep, out: Path, **kw) -> float:
    t0 = time.perf_counter()
    summary = run_sweep(sweep, out, **kw)
    if summary["errors"]:
        raise RuntimeError(f"{summary['errors']} runs failed in {out}")
    return time.perf_counter() - t0


def _results(out: Path) -> list[dict]:
    rows = pq.read_table(out / "results.parquet").drop_columns(["wall_s"]).to_pylist()
    return sorted(rows, key=lambda r: r["run_id"])


def _kill_and_resume(sweep_file: Path, out: Path, n_runs: int) -> list[Figure]:
    """Start the sweep as a CLI process, kill it once half its runs are written, resume it."""
    cmd = [sys.executable, "-m", "sitl.cli", "sweep", str(sweep_file), "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True)
    runs = out / "runs"
    while proc.poll() is None and len(list(runs.glob("*/result.json"))) < n_runs // 2:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_at_kill = len(list(runs.glob("*/result.json")))
    subprocess.run(cmd, cwd=ROOT, check=False)
    summary = json.loads((out / "summary.json").read_text())
    return [Figure("kill-and-resume: runs finished when killed", done_at_kill, "runs"),
            Figure("kill-and-resume: runs the resumed sweep ran", summary["ran"], "runs",
                   goal=f"= {n_runs} - finished ({n_runs - done_at_kill})"),
            Figure("kill-and-resume: runs in the final table", summary["runs"], "runs", goal=f"= {n_runs}")]


def run() -> list[Figure]:
    figures: list[Figure] = []
    base = ROOT / "scenarios" / "flight-only.yaml"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        f = tmp / "flight.yaml"
        f.write_text(FLIGHT.format(base=base))
        sweep = load_sweep(f)
        n = len(sweep.runs)
        rate = {}
        for workers in (1, 2):
            rate[workers] = n / _timed(sweep, tmp / f"flight{workers}", workers=workers) * 60.0
            figures.append(Figure(f"flight-only {n}-run sweep, {workers} worker(s)", rate[workers], "runs/min"))
        figures.append(Figure(f"flight-only {n}-run sweep: scaling efficiency with 2 workers",
                              rate[2] / (2 * rate[1]) * 100.0, "%", goal=">= 85 %"))
        from dask.distributed import LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            t_dask = _timed(sweep, tmp / "flight-dask", executor="dask", scheduler=cluster.scheduler_address)
        figures.append(Figure(f"flight-only {n}-run sweep, dask LocalCluster 2 workers", n / t_dask * 60.0,
                              "runs/min"))
        same = _results(tmp / "flight-dask") == _results(tmp / "flight2")
        figures.append(Figure("dask results identical to the local pool's (1 = yes)", float(same), "", goal="1"))
        figures += _kill_and_resume(f, tmp / "flight-resume", n)

        for w, h in ((640, 480), (1280, 720)):
            cf = tmp / f"camera{w}.yaml"
            cf.write_text(CAMERA.format(base=base, w=w, h=h))
            cs = load_sweep(cf)
            # build the reference bank (cached on disk) first, so both timings measure runs, not the cache
            warm = tmp / f"warm{w}.yaml"
            warm.write_text(CAMERA.format(base=base, w=w, h=h).replace("[5, 6, 7, 8]", "[6]")
                            + "  limits.max_sim_time_s: [2]\n")
            _timed(load_sweep(warm), tmp / f"warm{w}", workers=1)
            crate = {}
            for workers in (1, 2):
                crate[workers] = len(cs.runs) / _timed(cs, tmp / f"cam{w}-{workers}", workers=workers) * 60.0
                figures.append(Figure(f"camera + vision {w}x{h} 10 fps sweep, {workers} worker(s)", crate[workers],
                                      "runs/min", note=f"{len(cs.runs)} runs, 800 m approach"))
            figures.append(Figure(f"camera + vision {w}x{h}: scaling efficiency with 2 workers",
                                  crate[2] / (2 * crate[1]) * 100.0, "%", goal=">= 85 %"))
    return figures
