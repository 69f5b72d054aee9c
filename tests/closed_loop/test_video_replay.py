"""`runway-sitl vision` on the video a closed-loop run wrote reproduces the in-loop detections:
the onboard software is the same whether frames come from the renderer or from an H.264 file."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from sitl.bridges.references import bank_cache_key
from sitl.bridges.vision_seat import CACHE_DIR
from sitl.world.setup import prepare

SETTINGS = ["vision.enabled=true", "camera.width_px=320", "camera.height_px=240", "camera.fps=10",
            "approach.start_distance_m=600", "vision.start_distance_m=600"]


@pytest.mark.slow  # ~40 s: a closed-loop run and a replay of its video (make test-slow)
def test_vision_on_the_run_video_reproduces_the_in_loop_detections(tmp_path, root, data_dir):
    run_dir = tmp_path / "run"
    args = [sys.executable, "-m", "sitl.cli", "run", "flight-only", "--camera-video", "--quiet", "--out", str(run_dir)]
    for s in SETTINGS:
        args += ["--set", s]
    p = subprocess.run(args, capture_output=True, text=True, cwd=root)
    assert p.returncode in (0, 1), p.stderr
    prep = prepare("flight-only", dict(s.split("=") for s in SETTINGS) | {"vision.enabled": True,
                   "camera.width_px": 320, "camera.height_px": 240, "camera.fps": 10.0,
                   "approach.start_distance_m": 600.0, "vision.start_distance_m": 600.0})
    bank = CACHE_DIR / bank_cache_key(prep.world, prep.scenario, 12, "surf")
    assert (bank / "manifest.json").is_file()
    replay = tmp_path / "replay"
    v = subprocess.run([sys.executable, "-m", "sitl.cli", "vision", str(run_dir / "camera.mp4"), "--references",
                        str(bank), "--out", str(replay), "--no-video"], capture_output=True, text=True, cwd=root)
    assert v.returncode == 0, v.stderr
    loop = pq.read_table(run_dir / "detections.parquet").to_pydict()
    again = pq.read_table(replay / "detections.parquet").to_pydict()
    framed = [i for i, f in enumerate(loop["frame"]) if f is not None]
    assert len(framed) > 100
    n = min(len(framed), len(again["left_r_px"]))
    # In the loop the pipeline also has MAVLink attitude and height, which seed its first sideline
    # priors; the replay has only the video, so it needs a couple of seconds to converge. Compare
    # from frame 30 (3 s) on.
    start = 30
    n_cmp = n - start
    for side in ("left", "right"):
        diffs = []
        for k in range(start, n):
            a, b = loop[f"{side}_r_px"][framed[k]], again[f"{side}_r_px"][k]
            if a is not None and b is not None and np.isfinite(a) and np.isfinite(b):
                diffs.append(abs(a - b))
        # Both runs report the sideline on most frames (the replay, without attitude, loses some
        # in the last metres), and where both do they agree to H.264 noise.
        assert len(diffs) > 0.5 * n_cmp, side
        assert float(np.median(diffs)) < 2.5, side
