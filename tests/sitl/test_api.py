"""The README's Python API example runs as written (extracted from the README, run in a fresh
folder), and the API's pieces behave as documented."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import sitl

ROOT = Path(__file__).resolve().parents[2]


def readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- api-example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md has no ```python block after <!-- api-example -->"
    return m.group(1)


def test_the_readme_example_runs_as_written(tmp_path: Path) -> None:
    code = readme_example()
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=900,
                       env={**__import__("os").environ, "RUNWAY_SITL_CACHE": str(tmp_path / "cache")})
    assert p.returncode == 0, p.stdout + p.stderr
    assert "land" in p.stdout and (tmp_path / "runs").is_dir()


def test_api_run_and_load_result_round_trip(tmp_path: Path) -> None:
    result = sitl.run("flight-only", tmp_path / "r", {"seed": 4})
    again = sitl.load_result(tmp_path / "r" / "result.json")
    assert again == result and result.passed and result.outcome == "landed"
    assert sitl.fly("flight-only", {"seed": 4}) == result  # the same bits without writing anything


def test_api_errors_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(sitl.errors.InputError, match="approach.glideslope_deg"):
        sitl.prepare("flight-only", {"approach.glideslope_deg": "steep"})
    with pytest.raises(sitl.errors.InputError, match="no such file"):
        sitl.prepare(tmp_path / "nothing.yaml")
