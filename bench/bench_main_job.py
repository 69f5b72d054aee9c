"""The main job as a newcomer runs it (`make run`: the default closed-loop scenario), as a whole
process on all cores: with an empty cache (the reference bank rendered first) and with the bank
cached. Goal: about two minutes on 2 cores."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import Figure


def run() -> list[Figure]:
    exe = str(Path(sys.executable).with_name("runway-sitl"))
    figures = []
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "RUNWAY_SITL_CACHE": str(Path(tmp) / "cache")}
        for label in ("empty cache (bank rendered first)", "bank cached"):
            t0 = time.perf_counter()
            subprocess.run([exe, "run", "--out", "r", "--quiet"], cwd=tmp, env=env, check=True)
            figures.append(Figure(f"main job (default scenario, closed loop), {label}", time.perf_counter() - t0, "s",
                                  goal="about 120 s on 2 cores"))
        r = json.loads((Path(tmp) / "r" / "result.json").read_text())
    figures.append(Figure("main job: simulated time", r["sim_time_s"], "s", note=f"{r['camera']['frames']} frames, "
                          f"decision {r['vision']['decision']['action']}, outcome {r['outcome']}"))
    return figures
