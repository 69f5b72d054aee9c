"""The CLI as a user meets it: real processes, real files."""

import json
import os
import subprocess
import sys

import pytest


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "sitl.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_run_default_writes_the_result_folder_and_is_deterministic(tmp_path, root, data_dir):
    a, b = tmp_path / "a", tmp_path / "b"
    p1 = cli("run", "flight-only", "--out", str(a), cwd=root)
    assert p1.returncode == 0, p1.stderr
    assert "LANDED" in p1.stdout
    p2 = cli("run", "flight-only", "--out", str(b), "--quiet", cwd=root)
    assert p2.returncode == 0 and p2.stdout == ""
    for name in ("result.json", "trajectory.parquet", "mission.waypoints", "scenario.yaml", "telemetry.tlog"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    r = json.loads((a / "result.json").read_text())
    assert r["outcome"] == "landed" and r["passed"] is True
    assert not list(tmp_path.glob(".staging-*"))
    import pyarrow.parquet as pq

    t = pq.read_table(a / "trajectory.parquet")
    assert t.num_rows > 100 and "along_track_m" in t.column_names


def test_a_vision_run_is_the_same_in_another_process_layout(tmp_path, root, data_dir):
    # Lockstep determinism across processes, not only within one: another hash seed (which moves
    # the process's allocations) and OpenCV on one thread. A noisy, hazy camera with Canny puts
    # pixels exactly at thresholds drawn from the gradient's percentiles, where OpenCV's L2 Canny and
    # cv2.magnitude gave other bits (vision/edges.py); this run diverged at frame 61 before.
    args = ["run", "paper-base", "--quiet", "--set", "runway=05", "--set", "airport=EGFD",
            "--set", "vision.edges=canny", "--set", "camera.k1=-0.12", "--set", "camera.k2=0.03",
            "--set", "camera.noise_sigma=6", "--set", "camera.motion_blur=true",
            "--set", "weather.visibility_m=6000", "--set", "weather.overcast=0.5",
            "--set", "approach.start_distance_m=700", "--set", "limits.max_sim_time_s=12"]
    envs = [{"PYTHONHASHSEED": "0"}, {"PYTHONHASHSEED": "3", "OPENCV_FOR_THREADS_NUM": "1"}]
    procs = [subprocess.Popen([sys.executable, "-m", "sitl.cli", *args, "--out", str(tmp_path / f"r{i}")],
                              cwd=root, env={**os.environ, **env}, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for i, env in enumerate(envs)]
    outs = [p.communicate() for p in procs]
    import pyarrow.parquet as pq

    tables = []
    for i, p in enumerate(procs):
        assert p.returncode in (0, 1), outs[i][1]
        t = pq.read_table(tmp_path / f"r{i}" / "detections.parquet")
        tables.append(t.drop([c for c in t.column_names if c.startswith("ms_")]))
    assert tables[0].num_rows > 100
    assert sum(s is not None and s != "lost" for s in tables[0].column("status").to_pylist()) > 50
    assert tables[0].equals(tables[1])
    for name in ("trajectory.parquet", "truth.parquet"):
        assert (tmp_path / "r0" / name).read_bytes() == (tmp_path / "r1" / name).read_bytes(), name


def test_failed_criterion_exits_1(tmp_path, root, data_dir):
    p = cli("run", "flight-only", "--out", str(tmp_path / "o"), "--set", "expect.outcome=go-around", cwd=root)
    assert p.returncode == 1
    assert "[FAIL] outcome" in p.stdout


BAD = {
    "glideslope": ("airport: EGFD\nrunway: '17'\napproach: {glideslope_deg: 13}\n", "approach.glideslope_deg"),
    "yaml": ("airport: [EGFD\n", "invalid YAML"),
    "airport": ("airport: QQQQ\nrunway: '17'\n", "unknown airport 'QQQQ'"),
    "runway": ("airport: EGFD\nrunway: '18'\n", "runway '18' not found at EGFD"),
    "key": ("airport: EGFD\nrunway: '17'\nwnd: {}\n", "wnd: unknown key"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_one_line_exit_2_nothing_written(case, tmp_path, root, data_dir):
    text, expected = BAD[case]
    sc = tmp_path / "bad.yaml"
    sc.write_text(text)
    out = tmp_path / "out"
    p = cli("run", str(sc), "--out", str(out), cwd=root)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and str(sc) in lines[0]
    assert not out.exists() and not list(tmp_path.glob(".staging-*"))


def test_mission_with_unsupported_command_exit_2(tmp_path, root, data_dir):
    m = tmp_path / "m.waypoints"
    m.write_text(
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t52.81\t-4.13\t6\t1\n"
        "1\t0\t2\t183\t5\t1500\t0\t0\t0\t0\t0\t1\n"
    )
    sc = tmp_path / "s.yaml"
    sc.write_text(f"airport: EGFD\nrunway: '17'\nmission: {m}\n")
    p = cli("run", str(sc), "--out", str(tmp_path / "out"), cwd=root)
    assert p.returncode == 2
    assert "item 1" in p.stderr and "MAV_CMD_DO_SET_SERVO (183)" in p.stderr
    assert not (tmp_path / "out").exists()


def test_help_and_scenarios(root):
    p = cli("run", "--help")
    assert p.returncode == 0 and "--out" in p.stdout and "--set" in p.stdout
    p = cli("scenarios", cwd=root)
    assert p.returncode == 0 and "default" in p.stdout and "circuit" in p.stdout


def test_tlog_opens_in_mavlogdump_with_the_decision(tmp_path, root, data_dir):
    from pathlib import Path

    out = tmp_path / "ga"
    p = cli("run", "flight-only", "--out", str(out), "--set", "approach.go_around_at_height_m=30", "--quiet", cwd=root)
    assert p.returncode == 1  # the default scenario expects a landing
    dump = Path(sys.executable).with_name("mavlogdump.py")
    types = "COMMAND_LONG,COMMAND_ACK,HEARTBEAT"
    d = subprocess.run([sys.executable, str(dump), "--types", types, str(out / "telemetry.tlog")],
                       capture_output=True, text=True)
    assert d.returncode == 0, d.stderr
    assert "COMMAND_LONG {target_system : 1, target_component : 1, command : 191" in d.stdout  # DO_GO_AROUND
    assert "COMMAND_ACK {command : 191, result : 0" in d.stdout  # ACCEPTED
    assert d.stdout.count("HEARTBEAT") > 100


def test_set_keeps_runway_designators_as_text():
    from sitl.config.overrides import parse_set as _parse_set

    assert _parse_set(["runway=05", "approach.glideslope_deg=8", "wind.turbulence=light", "camera.k1=-0.1"]) == {
        "runway": "05", "approach.glideslope_deg": 8, "wind.turbulence": "light", "camera.k1": -0.1}


def test_live_onboard_niceness_out_of_range_exit_2(tmp_path, root, data_dir):
    out = tmp_path / "out"
    p = cli("run", "flight-only", "--live", "--onboard-nice", "25", "--out", str(out), cwd=root)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--onboard-nice" in lines[0] and "0..19" in lines[0], p.stderr
    assert not out.exists()
