"""The one writer: atomic files, staged folders, the run folder; and safe names."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.config.names import safe_name
from sitl.errors import InputError
from sitl.output.atomic import atomic_write, remove_stale, staged_folder
from sitl.output.run_folder import RunFolder


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path) -> None:
    atomic_write(tmp_path / "a.txt", "old")

    def boom(p: Path) -> None:
        p.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "a.txt", boom)
    assert (tmp_path / "a.txt").read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    assert oct((tmp_path / "a.txt").stat().st_mode & 0o777) == "0o644"


def test_staged_folder_swaps_whole_or_not_at_all(tmp_path: Path) -> None:
    target = tmp_path / "bank"
    with staged_folder(target) as s:
        (s / "x").write_text("1")
    with pytest.raises(ValueError), staged_folder(target) as s:
        (s / "y").write_text("2")
        raise ValueError
    assert sorted(p.name for p in target.iterdir()) == ["x"] and [p.name for p in tmp_path.iterdir()] == ["bank"]


def test_remove_stale_spares_live_writers(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    (tmp_path / f".out.tmp-{dead_pid}-abc").mkdir()
    (tmp_path / f".out.tmp-{os.getppid()}-def").mkdir()  # a live process's (our parent's)
    (tmp_path / "out").mkdir()
    assert remove_stale(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", f".out.tmp-{os.getppid()}-def"])


def test_run_folder_publishes_together_result_last_and_never_mixes_runs(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with RunFolder(out) as f:
        f.write_text("camera.mp4", "video")
        f.publish({"passed": True})
    with RunFolder(out) as f:  # a second run without the video: the old video must not stay beside it
        f.write_table("trajectory.parquet", {"t": [0.0, 1.0]})
        assert not (out / "trajectory.parquet").exists()  # staged, not yet visible
        f.publish({"passed": False})
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.parquet"]
    assert json.loads((out / "result.json").read_text()) == {"passed": False}
    with pytest.raises(RuntimeError), RunFolder(out) as f:
        f.write_text("scenario.yaml", "x")
        raise RuntimeError("crash")
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.parquet"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # the staging is gone
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        RunFolder(tmp_path / "file")


@pytest.mark.parametrize(("name", "safe"), [("../../x", "x"), ("/etc/passwd", "etc_passwd"), ("a b", "a_b"),
                                             ("..", "unnamed"), ("cl-clear-6deg", "cl-clear-6deg")])
def test_safe_name(name: str, safe: str) -> None:
    assert safe_name(name) == safe and "/" not in safe_name(name)
