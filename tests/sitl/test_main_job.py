"""The main job, as a newcomer runs it: ``runway-sitl run`` with no scenario flies the default
closed loop (camera, vision, decision, landing), prints the decision with its reasons and then the
outcome, and writes the run folder with the overlay video and the one-page report.

The default suite runs it at a reduced camera size (the same code path); ``make run`` runs the
shipped settings (about two minutes on 2 cores, see ``make bench``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq

SMALL = ["--set", "camera.width_px=320", "--set", "camera.height_px=180", "--set", "vision.start_distance_m=900",
         "--set", "approach.start_distance_m=900"]


def test_run_without_a_scenario_is_the_closed_loop(tmp_path: Path) -> None:
    out = tmp_path / "main"
    env = {**os.environ, "RUNWAY_SITL_CACHE": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-m", "sitl.cli", "run", *SMALL, "--out", str(out)], capture_output=True,
                       text=True, cwd=tmp_path, env=env, timeout=900)
    assert p.returncode == 0, p.stdout + p.stderr
    lines = p.stdout.splitlines()
    decision = next(i for i, s in enumerate(lines) if s.strip().startswith("decision: LAND"))
    outcome = next(i for i, s in enumerate(lines) if s.strip().startswith("outcome: LANDED"))
    assert decision < outcome and lines[decision + 1].strip().startswith("- ")  # the reasons follow the decision
    for name in ("result.json", "overlay.mp4", "report.html", "detections.parquet", "truth.parquet",
                 "trajectory.parquet", "telemetry.tlog", "scenario.yaml", "mission.waypoints"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    r = json.loads((out / "result.json").read_text())
    assert r["scenario"] == "default" and r["vision"]["decision"]["action"] == "land" and r["passed"]
    assert r["camera"]["width_px"] == 320
    page = (out / "report.html").read_text()
    assert "Decision:</b> LAND" in page and "Outcome:</b> LANDED" in page and page.count("data:image/png") >= 4
    import av

    with av.open(str(out / "overlay.mp4")) as c:
        frames = sum(1 for _ in c.decode(video=0))
    assert frames == len(pq.read_table(out / "detections.parquet").column("frame").drop_null())
    assert not list(tmp_path.glob(".main.tmp-*"))  # staging removed
