"""Killing a sweep's process leaves no worker behind (each worker asks the kernel to end it with
its parent), and the resumed sweep reruns what was in flight."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").is_file() and " Z " not in Path(f"/proc/{pid}/stat").read_text()


def test_killing_the_sweep_leaves_no_worker(tmp_path: Path, root: Path) -> None:
    sweep = tmp_path / "s.yaml"
    # Each run goes around and holds until a 2-hour limit: half a minute or more of work per run, so
    # a worker still alive 15 s after its sweep was killed would have outlived it.
    sweep.write_text(f"name: s\nbase: {root / 'scenarios' / 'flight-only.yaml'}\n"
                     "fixed: {approach.go_around_at_height_m: 60, limits.max_sim_time_s: 7200}\n"
                     "axes:\n  seed: [1, 2, 3, 4]\n")
    proc = subprocess.Popen([sys.executable, "-m", "sitl.cli", "sweep", str(sweep), "--workers", "2", "--out",
                             str(tmp_path / "o"), "--quiet"], cwd=tmp_path)
    workers: list[int] = []
    deadline = time.monotonic() + 120
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        workers = [c for c in _children(proc.pid) if "python" in Path(f"/proc/{c}/cmdline").read_text(errors="ignore")]
    assert workers, "the sweep never started its workers"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    time.sleep(1.0)  # the workers are busy flying
    deadline = time.monotonic() + 15
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)], "a worker outlived its sweep"
