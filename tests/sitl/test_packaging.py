"""A wheel built from the repository, installed (not editable) into a fresh virtual environment,
runs a shipped scenario and a shipped sweep from an unrelated folder, with no ``../shared`` and no
checkout beside it: the data, scenarios, missions, aircraft and edge model are package data."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(tmp / "dist"), str(ROOT)], check=True, capture_output=True, timeout=600)
    wheel = next((tmp / "dist").glob("runway_sitl-*.whl"))
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True, timeout=300)
    # The dependencies come from this environment's site-packages (no registry in tests); the rig's
    # own code comes from the wheel only: the checkout's editable finder is not on the path.
    site = Path(subprocess.check_output([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                        text=True).strip())
    deps = Path(sysconfig.get_paths()["purelib"])
    (site / "zz_deps.pth").write_text(str(deps) + "\n")
    return venv


def _run(venv: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RUNWAY_SITL_DATA")}
    env["RUNWAY_SITL_CACHE"] = str(cwd / "cache")
    return subprocess.run([str(venv / "bin" / "runway-sitl"), *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=900)


def test_the_wheel_carries_the_package_data(installed: Path, tmp_path: Path) -> None:
    code = ("import sitl, sitl.config.paths as p, vision.edges as e; print(sitl.__file__); "
            "print(p.runway_data_dir()); print(e.DEFAULT_SF_MODEL)")
    out = subprocess.check_output([str(installed / "bin" / "python"), "-c", code], cwd=tmp_path, text=True)
    where, data, model = out.split()
    assert not Path(where).is_relative_to(ROOT) and Path(where).is_relative_to(installed)
    assert (Path(data) / "ourairports-runways.parquet").is_file() and Path(model).is_file()


@pytest.mark.slow  # 17-26 s: the default suite stays within its 15 minutes
def test_the_installed_wheel_runs_a_scenario_and_a_sweep_anywhere(installed: Path, tmp_path: Path) -> None:
    p = _run(installed, "run", "circuit", "--out", "r", "--quiet", cwd=tmp_path)  # a mission file inside
    assert p.returncode in (0, 1), p.stderr
    assert json.loads((tmp_path / "r" / "result.json").read_text())["runway"]["airport"] == "EGFD"
    sweep = tmp_path / "mine.yaml"
    sweep.write_text("name: mine\nbase: flight-only\naxes:\n  approach.glideslope_deg: [5, 7]\n")
    p = _run(installed, "sweep", str(sweep), "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "runs" / "sweeps" / "mine" / "summary.json").read_text())["passed"] == 2
    p = _run(installed, "scenarios", cwd=tmp_path)
    assert "default" in p.stdout and "flight-only" in p.stdout and "paper-base" in p.stdout
