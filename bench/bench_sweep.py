"""Sweep throughput: runs per minute with 1 and 2 local workers, and the scaling efficiency
(goal >= 85 % with 2 workers). Flight-only runs (no camera) of the default approach."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.common import Figure
from sitl.sweep import load_sweep, run_sweep

SWEEP = """
name: bench
base: {base}
mode: grid
axes:
  approach.glideslope_deg: [4, 6, 8, 10]
  seed: [1, 2]
"""


def run() -> list[Figure]:
    root = Path(__file__).resolve().parents[1]
    figures = []
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "bench.yaml"
        f.write_text(SWEEP.format(base=root / "scenarios" / "default.yaml"))
        sweep = load_sweep(f)
        for workers in (1, 2):
            t0 = time.perf_counter()
            run_sweep(sweep, Path(tmp) / f"out{workers}", workers=workers)
            rates[workers] = len(sweep.runs) / (time.perf_counter() - t0) * 60.0
            figures.append(Figure(f"flight-only sweep, {workers} worker(s)", rates[workers], "runs/min"))
    figures.append(Figure("scaling efficiency with 2 workers", rates[2] / (2 * rates[1]) * 100.0, "%", goal=">= 85 %"))
    return figures
