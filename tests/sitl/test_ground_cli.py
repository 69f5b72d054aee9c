"""Bad input for the ground and the GPU choice: `--gl-device` / `$RUNWAY_SITL_GL_DEVICE` values and scene files
are input errors (exit 2) naming them, before anything is written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from sitl.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_a_bad_gl_device_value_is_bad_input(capsys):
    assert main(["render", "default", "--distance", "500", "--out", "x.png", "--gl-device", "nvidia"]) == 2
    err = capsys.readouterr().err
    assert "--gl-device" in err and "nvidia" in err and "auto, llvmpipe or a device index" in err


def test_an_index_past_the_devices_is_bad_input(tmp_path):
    # A fresh process: the renderer is made once per process, from the environment the option sets.
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("RUNWAY_SITL_GL_DEVICE", None)
    proc = subprocess.run([sys.executable, "-m", "sitl.cli", "render", "default", "--distance", "500",
                           "--out", str(tmp_path / "x.png"), "--gl-device", "9"],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "RUNWAY_SITL_GL_DEVICE / --gl-device: 9: GL device index 9 out of range" in proc.stderr
    assert not (tmp_path / "x.png").exists()


def test_a_missing_elevation_file_stops_the_run_before_anything_is_written(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\nrunway_geometry: {threshold_lat_deg: 47, threshold_lon_deg: 11, heading_deg: 90}\n"
                        "scene: {elevation: maps/dem.tif}\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "scene.elevation" in err and "dem.tif" in err and "no such file" in err
    assert not (tmp_path / "out").exists()
