"""Start-up as a user meets it, as whole processes: ``runway-sitl --help``, a runway lookup in
the vendored data, and a default flight-only run (goal: start-up well under a second; the run's
time beyond the flight itself is imports and setup)."""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import Figure


def _wall(cmd: list[str], repeat: int, cwd: str) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=cwd, check=True, capture_output=True)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def run() -> list[Figure]:
    exe = str(Path(sys.executable).with_name("runway-sitl"))
    with tempfile.TemporaryDirectory() as tmp:
        help_s = _wall([exe, "--help"], 7, tmp)
        lookup = ("import time; t=time.perf_counter(); from sitl.world.runway_data import airport_runways; "
                  "airport_runways('EGFD'); print(time.perf_counter()-t)")
        out = subprocess.run([sys.executable, "-c", lookup], cwd=tmp, check=True, capture_output=True, text=True)
        lookup_s = float(out.stdout.strip())
        run_s = _wall([exe, "run", "flight-only", "--out", "r", "--quiet"], 3, tmp)
        imports = subprocess.run([sys.executable, "-X", "importtime", "-m", "sitl.cli", "run", "flight-only",
                                  "--out", "r2", "--quiet"], cwd=tmp, check=True, capture_output=True, text=True)
        loaded = {line.split("|")[-1].strip().split(".")[0] for line in imports.stderr.splitlines() if "|" in line}
    heavy = [m for m in ("cv2", "filterpy", "moderngl", "av", "numba", "matplotlib", "vision", "scenes") if m in loaded]
    return [
        Figure("runway-sitl --help, whole process", help_s, "s", goal="< 1 s"),
        Figure("one airport's runways from the vendored table (import + lookup)", lookup_s, "s"),
        Figure("runway-sitl run flight-only (150 s simulated), whole process", run_s, "s"),
        Figure("camera/vision modules imported by a flight-only run", float(len(heavy)), "modules", goal="0",
               note=", ".join(heavy) or "none"),
    ]
