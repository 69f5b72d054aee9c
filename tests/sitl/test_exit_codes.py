"""Exit codes tell a crash of the rig from a failed criterion: 0 every criterion held, 1 one
failed, 2 bad input, 3 an internal error (one line on stderr, the traceback in the run folder)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest


def _cli(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, **(env or {})}, timeout=600)


def test_codes_0_1_2(tmp_path: Path) -> None:
    assert _cli("run", "flight-only", "--out", str(tmp_path / "a"), "--quiet", cwd=tmp_path).returncode == 0
    p = _cli("run", "flight-only", "--out", str(tmp_path / "b"), "--set", "expect.outcome=go-around", "--quiet",
             cwd=tmp_path)
    assert p.returncode == 1 and json.loads((tmp_path / "b" / "result.json").read_text())["passed"] is False
    p = _cli("run", "flight-only", "--set", "approach.glideslope_deg=banana", "--out", str(tmp_path / "c"),
             cwd=tmp_path)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and not (tmp_path / "c").exists()


def test_an_internal_error_exits_3_with_its_traceback_in_the_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "crash"
    p = _cli("run", "flight-only", "--out", str(out), cwd=tmp_path, env={"RUNWAY_SITL_FAULT": "sim:3.0"})
    assert p.returncode == 3, p.stdout + p.stderr
    assert p.stderr.count("\n") == 1 and "internal error" in p.stderr and str(out / "run.log") in p.stderr
    log = (out / "run.log").read_text()
    assert "Traceback" in log and "InjectedFault" in log
    doc = json.loads((out / "result.json").read_text())
    assert doc["outcome"] == "error" and doc["error"]["kind"] == "internal" and doc["passed"] is False


def test_a_sweep_with_an_internal_error_exits_3(tmp_path: Path, root: Path) -> None:
    sweep = tmp_path / "s.yaml"
    sweep.write_text(f"name: s\nbase: {root / 'scenarios' / 'flight-only.yaml'}\naxes:\n  seed: [1, 2]\n")
    p = _cli("sweep", str(sweep), "--out", str(tmp_path / "o"), "--quiet", cwd=tmp_path,
             env={"RUNWAY_SITL_FAULT": "sim:1.0,seed=2"})
    assert p.returncode == 3
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["internal_errors"] == 1 and summary["runs"] == 2  # the other run went on


@pytest.mark.slow
def test_make_paper_stops_on_an_internal_error(tmp_path: Path, root: Path) -> None:
    env = {"RUNWAY_SITL_FAULT": "sim:0.5", "SWEEPS_OUT": str(tmp_path / "sweeps"), "RESULTS": str(tmp_path / "res"),
           "RUNWAY_SITL_CACHE": str(tmp_path / "cache")}
    p = subprocess.run(["make", "-s", "paper-pitch"], cwd=root, capture_output=True, text=True,
                       env={**os.environ, **env}, timeout=1800)
    assert p.returncode != 0 and not (tmp_path / "res" / "paper-pitch").exists(), p.stdout[-2000:] + p.stderr[-2000:]
