"""Hostile files and flags at the hall: each is refused with exit 2 and one short line naming
what is wrong, before any flight, and nothing is written outside the output folder asked for."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _cli(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


def _one_line_exit_2(p: subprocess.CompletedProcess, *words: str) -> None:
    assert p.returncode == 2, p.stdout + p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("runway-sitl: error: "), p.stderr
    assert len(p.stderr) < 600 and "Traceback" not in p.stderr
    for w in words:
        assert w in p.stderr, p.stderr


BASE = "name: h\nairport: EGFD\nrunway: '17'\n"
BAD_FILES = {
    "not_utf8": (b"name: caf\xe9\nairport: EGFD\nrunway: '17'\n", "not UTF-8"),
    "alias_bomb": (("a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True))).encode(), "too complex"),
    "cyclic_alias": (b"camera: &c {offset_m: *c}\n", "too complex"),
    "huge_value": ((BASE + "description: " + "x" * 2_000_000 + "\n").encode(), "at most"),
    "nan_elevation": (b"name: h\nrunway_geometry: {threshold_lat_deg: 50, threshold_lon_deg: 1, heading_deg: 90, "
                      b"elevation_m: .nan}\n", "runway_geometry.elevation_m"),
    "inf_k1": ((BASE + "camera: {k1: .inf}\n").encode(), "camera.k1"),
    "huge_elevation": (b"name: h\nrunway_geometry: {threshold_lat_deg: 50, threshold_lon_deg: 1, heading_deg: 90, "
                       b"elevation_m: 1e300}\n", "elevation_m"),
    "displaced_past_the_end": (b"name: h\nrunway_geometry: {threshold_lat_deg: 50, threshold_lon_deg: 1, "
                               b"heading_deg: 90, length_m: 1500, displaced_threshold_m: 5000}\n", "displaced"),
    "box_inside_out": ((BASE + "expect: {touchdown: {along_min_m: 500, along_max_m: 100}}\n").encode(), "along_min_m"),
    "seed_true": ((BASE + "seed: true\n").encode(), "seed"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_scenario_files(case: str, tmp_path: Path) -> None:
    content, word = BAD_FILES[case]
    (tmp_path / "s.yaml").write_bytes(content)
    p = _cli("run", "s.yaml", "--out", "o", cwd=tmp_path)
    _one_line_exit_2(p, word)
    assert not (tmp_path / "o").exists()


BAD_FLAGS = {
    "set_not_yaml": (["run", "flight-only", "--set", "name=@x"], "--set"),
    "set_open_list": (["run", "flight-only", "--set", "x=["], "--set"),
    "set_bad_key": (["run", "flight-only", "--set", "../x=1"], "--set"),
    "port_out_of_range": (["autopilot", "flight-only", "--mavlink-port", "70000"], "--mavlink-port"),
    "host_not_an_address": (["autopilot", "flight-only", "--mavlink-host", "999.1.1.1"], "--mavlink-host"),
    "speedup_zero": (["autopilot", "flight-only", "--speedup", "0"], "--speedup"),
    "live_with_camera_video": (["run", "default", "--live", "--camera-video"], "--camera-video"),
    "workers_zero": (["sweep", "glideslope-wind", "--workers", "0"], "--workers"),
}


@pytest.mark.parametrize("case", sorted(BAD_FLAGS))
def test_bad_flags(case: str, tmp_path: Path) -> None:
    args, word = BAD_FLAGS[case]
    _one_line_exit_2(_cli(*args, "--out", "o", cwd=tmp_path) if "--out" not in args else _cli(*args, cwd=tmp_path),
                     word)


def test_an_output_folder_that_cannot_be_written_is_found_before_the_flight(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    t0 = time.monotonic()
    _one_line_exit_2(_cli("run", "flight-only", "--out", "afile", cwd=tmp_path), "not a folder")
    locked = tmp_path / "locked"
    locked.mkdir()
    (locked / "out").mkdir()
    os.chmod(locked / "out", 0o500)
    try:
        if os.geteuid() != 0:  # root writes anywhere: the permission case is only for users
            _one_line_exit_2(_cli("run", "flight-only", "--out", "locked/out", cwd=tmp_path), "cannot be written")
    finally:
        os.chmod(locked / "out", 0o700)
    assert time.monotonic() - t0 < 120  # refused, not flown (a flight-only run is ~2 s; this is a hang guard)


def test_a_name_is_never_a_path(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("name: ../../escaped\nairport: EGFD\nrunway: '17'\nlimits: {max_sim_time_s: 5}\n")
    (tmp_path / "work").mkdir()
    p = _cli("run", "../s.yaml", "--quiet", cwd=tmp_path / "work")
    assert p.returncode == 1, p.stderr  # a 5 s flight times out: criteria fail, as they should
    assert (tmp_path / "work" / "runs" / "escaped" / "result.json").is_file()
    assert not (tmp_path / "escaped").exists() and not (tmp_path.parent / "escaped").exists()


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sigterm_during_a_real_time_flight_writes_what_was_flown(tmp_path: Path) -> None:
    port = str(_free_udp_port())
    proc = subprocess.Popen([sys.executable, "-m", "sitl.cli", "autopilot", "flight-only", "--mavlink-port", port,
                             "--out", "o", "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".o.tmp-*")) and time.monotonic() < deadline:  # the run has started
        time.sleep(0.1)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err  # stopped: the run did not end well, and says why
    import json

    r = json.loads((tmp_path / "o" / "result.json").read_text())
    assert r["outcome"] == "stopped" and r["stopped"] == "SIGTERM" and 0.5 < r["sim_time_s"] < 100
    assert (tmp_path / "o" / "trajectory.parquet").is_file()
    assert not list(tmp_path.glob(".o.tmp-*"))
