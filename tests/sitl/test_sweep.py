"""Sweeps: validation before any run, failures recorded, resume, crash isolation, dask."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sitl.config.sweepfile import load_sweep
from sitl.errors import InputError
from sitl.evaluation import sweep as sw


def _sweep_file(tmp_path: Path, root: Path, axes: str, name: str = "t") -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(f"name: {name}\nbase: {root / 'scenarios' / 'flight-only.yaml'}\nmode: grid\n"
                 f"fixed:\n  limits.max_sim_time_s: 30\naxes:\n{axes}")
    return p


def test_typo_in_axis_fails_before_any_run(tmp_path, root, data_dir):
    p = _sweep_file(tmp_path, root, "  approach.glidslope_deg: [4, 6]\n")
    with pytest.raises(InputError) as exc:
        load_sweep(p)
    assert "axes.approach.glidslope_deg" in exc.value.one_line()
    p = _sweep_file(tmp_path, root, "  approach.glideslope_deg: [4, 13]\n")
    with pytest.raises(InputError, match=r"run 1 \(approach.glideslope_deg\)"):
        load_sweep(p)


def test_grid_and_random_expansion(tmp_path, root, data_dir):
    s = load_sweep(_sweep_file(tmp_path, root, "  approach.glideslope_deg: [4, 6, 8]\n  seed: [1, 2]\n"))
    assert len(s.runs) == 6 and len({r.run_id for r in s.runs}) == 6
    assert s.runs[0].overrides == {"limits.max_sim_time_s": 30, "approach.glideslope_deg": 4, "seed": 1}
    p = tmp_path / "r.yaml"
    p.write_text(f"name: r\nbase: {root / 'scenarios' / 'flight-only.yaml'}\nmode: random\nsamples: 20\nseed: 3\n"
                 "axes:\n  approach.glideslope_deg: {min: 4, max: 10}\n  wind.turbulence: [none, light]\n")
    a, b = load_sweep(p), load_sweep(p)
    assert [r.overrides for r in a.runs] == [r.overrides for r in b.runs]  # seeded
    gs = [r.overrides["approach.glideslope_deg"] for r in a.runs]
    assert all(4 <= g <= 10 for g in gs) and len(set(gs)) == 20


def test_failed_run_is_recorded_and_the_sweep_goes_on_and_resumes(tmp_path, root, data_dir):
    p = _sweep_file(tmp_path, root, "  mission: [null, /nonexistent/x.waypoints]\n  approach.glideslope_deg: [6, 8]\n")
    s = load_sweep(p)
    out = tmp_path / "out"
    summary = sw.run_sweep(s, out, workers=2)
    assert summary["runs"] == 4 and summary["errors"] == 2 and summary["ran"] == 4
    table = pq.read_table(out / "results.parquet").to_pydict()
    errors = [e for e in table["error"] if e]
    assert len(errors) == 2 and all("no such mission file" in e for e in errors)
    junit = (out / "junit.xml").read_text()
    assert junit.count("<testcase") == 4 and junit.count("<error") == 2 and junit.count("<failure") == 2
    # Kill-and-resume: remove one finished run; only it runs again.
    victim = s.runs[0].run_id
    (out / "runs" / victim / "result.json").unlink()
    again = sw.run_sweep(s, out, workers=1)
    assert again["ran"] == 1 and again["skipped"] == 3
    assert json.loads((out / "summary.json").read_text())["runs"] == 4


def test_a_worker_that_dies_is_isolated(tmp_path, root, data_dir, monkeypatch):
    # The run of seed 2 ends its worker process at once, as a segfault in a native library would
    # ($RUNWAY_SITL_FAULT reaches the workers through the environment, whatever the start method).
    monkeypatch.setenv("RUNWAY_SITL_FAULT", "exit:1.0,seed=2")
    s = load_sweep(_sweep_file(tmp_path, root, "  seed: [1, 2, 3, 4]\n"))
    summary = sw.run_sweep(s, tmp_path / "out", workers=2)
    assert summary["runs"] == 4 and summary["errors"] == 1 and summary["internal_errors"] == 1
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pydict()
    crashed = [rid for rid, e in zip(rows["run_id"], rows["error"], strict=True) if e]
    assert crashed == [s.runs[1].run_id]  # exactly the run that died, not its neighbours
    assert "worker process died" in rows["error"][1]
    # A resumed sweep runs the dead worker's run again (here it dies again: the fault is still set).
    again = sw.run_sweep(s, tmp_path / "out", workers=1)
    assert again["ran"] == 1 and again["skipped"] == 3


def test_an_internal_error_in_a_run_is_recorded_with_its_traceback(tmp_path, root, data_dir, monkeypatch):
    monkeypatch.setenv("RUNWAY_SITL_FAULT", "sim:2.0,seed=1")
    s = load_sweep(_sweep_file(tmp_path, root, "  seed: [1, 2]\n"))
    summary = sw.run_sweep(s, tmp_path / "out", workers=1)
    assert summary["internal_errors"] == 1 and summary["runs"] == 2
    run = tmp_path / "out" / "runs" / s.runs[0].run_id
    doc = json.loads((run / "result.json").read_text())
    assert doc["outcome"] == "error" and doc["error"]["kind"] == "internal" and doc["error"]["log"] == "run.log"
    assert "InjectedFault" in (run / "run.log").read_text()


def test_dask_local_cluster_gives_identical_results(tmp_path, root, data_dir):
    from dask.distributed import LocalCluster

    s = load_sweep(_sweep_file(tmp_path, root, "  approach.glideslope_deg: [4, 10]\n  wind.turbulence: [light]\n"))
    sw.run_sweep(s, tmp_path / "local", workers=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        sw.run_sweep(s, tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address)
    for r in s.runs:
        a = json.loads((tmp_path / "local" / "runs" / r.run_id / "result.json").read_text())
        b = json.loads((tmp_path / "dask" / "runs" / r.run_id / "result.json").read_text())
        a["sweep"].pop("wall_s"), b["sweep"].pop("wall_s")
        assert a == b


def test_cli_sweep(tmp_path, root, data_dir):
    import subprocess
    import sys

    p = _sweep_file(tmp_path, root, "  approach.glideslope_deg: [6]\n")
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "sweep", str(p), "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True, cwd=root)
    assert r.returncode == 1  # a 30 s limit cannot land: the criteria fail, and the exit code says so
    assert (tmp_path / "o" / "junit.xml").is_file()
    bad = _sweep_file(tmp_path, root, "  wnd.speed_kt: [5]\n", name="bad")
    r = subprocess.run([sys.executable, "-m", "sitl.cli", "sweep", str(bad), "--out", str(tmp_path / "b")],
                       capture_output=True, text=True, cwd=root)
    assert r.returncode == 2 and "axes.wnd.speed_kt" in r.stderr and not (tmp_path / "b").exists()


def _cases_file(tmp_path: Path, root: Path, cases: str, axes: str = "  seed: [1, 2]\n") -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(f"name: c\nbase: {root / 'scenarios' / 'flight-only.yaml'}\nmode: grid\n"
                 f"fixed:\n  limits.max_sim_time_s: 30\ncases:\n{cases}axes:\n{axes}")
    return p


def test_cases_are_crossed_with_the_axes(tmp_path, root, data_dir):
    s = load_sweep(_cases_file(tmp_path, root, "  - {name: clear, set: {}}\n"
                                  "  - {name: murk, group: fog, set: {weather.visibility_m: 800}}\n"))
    assert [(r.case, r.case_group, r.overrides.get("seed")) for r in s.runs] == [
        ("clear", "clear", 1), ("clear", "clear", 2), ("murk", "fog", 1), ("murk", "fog", 2)]
    assert s.runs[2].overrides == {"limits.max_sim_time_s": 30, "weather.visibility_m": 800, "seed": 1}
    assert len({r.run_id for r in s.runs}) == 4 and s.has_cases
    # two cases with the same overrides are still two runs
    twins = load_sweep(_cases_file(tmp_path, root, "  - {name: a, set: {}}\n  - {name: b, set: {}}\n"))
    assert twins.runs[0].run_id != twins.runs[2].run_id


def test_bad_case_fails_before_any_run_naming_it(tmp_path, root, data_dir):
    p = _cases_file(tmp_path, root, "  - {name: ok, set: {}}\n  - {name: bad, set: {weather.visibilty_m: 800}}\n")
    with pytest.raises(InputError) as exc:
        load_sweep(p)
    assert "cases[1] (bad).set" in exc.value.one_line() and "visibilty_m" in exc.value.one_line()
    p = _cases_file(tmp_path, root, "  - {name: a, set: {}}\n  - {name: a, set: {}}\n")
    with pytest.raises(InputError, match="case names must be unique: a"):
        load_sweep(p)


def test_case_is_recorded_in_results_and_tables(tmp_path, root, data_dir):
    s = load_sweep(_cases_file(tmp_path, root, "  - {name: calm, set: {}}\n"
                                  "  - {name: gusty, group: wind, set: {wind.gust_kt: 10}}\n", "  seed: [1]\n"))
    out = tmp_path / "out"
    sw.run_sweep(s, out, workers=1)
    rec = json.loads((out / "runs" / s.runs[1].run_id / "result.json").read_text())
    assert rec["sweep"]["case"] == {"name": "gusty", "group": "wind"}
    rows = pq.read_table(out / "results.parquet").to_pydict()
    assert rows["case"] == ["calm", "gusty"] and rows["case_group"] == ["calm", "wind"]
    assert 'name="00001-' in (out / "junit.xml").read_text() and "case=gusty" in (out / "junit.xml").read_text()
    from sitl.evaluation import report as rp

    rp.build_report(out, tmp_path / "rep")
    saved = json.loads((tmp_path / "rep" / "metrics.json").read_text())["runs"]
    assert [(r["settings"]["case"], r["settings"]["condition"]) for r in saved] == [("calm", "calm"),
                                                                                   ("gusty", "wind")]
    md = (tmp_path / "rep" / "tables.md").read_text()
    assert "| wind/gusty | 1 |" in md and "| calm | 1 |" in md


def test_shipped_sweeps_load(root, data_dir):
    for f in sorted((root / "scenarios" / "sweeps").glob("*.yaml")):
        s = load_sweep(f)
        assert s.runs, f.name
    assert len(load_sweep(root / "scenarios" / "sweeps" / "paper-tables.yaml").runs) == 20


def test_a_rerun_runs_again_what_changed_in_its_inputs_and_only_that(tmp_path, root, data_dir):
    """Finished runs are skipped only when their inputs are the same: an edited base scenario reruns
    every run, an edited mission file the runs that fly it; a result without the inputs' digest (an
    older rig's) is not taken as done."""
    import shutil

    base = tmp_path / "base.yaml"
    shutil.copy(root / "scenarios" / "flight-only.yaml", base)
    mission = tmp_path / "m.waypoints"
    src_mission = next((root / "missions").glob("*.waypoints"))
    shutil.copy(src_mission, mission)
    p = tmp_path / "s.yaml"
    p.write_text(f"name: s\nbase: {base}\nmode: grid\nfixed:\n  limits.max_sim_time_s: 5\n"
                 f"axes:\n  mission: [null, {mission}]\n")
    s = load_sweep(p)
    out = tmp_path / "out"
    first = sw.run_sweep(s, out, workers=1)
    assert first["ran"] == 2
    docs = {r.run_id: json.loads((out / "runs" / r.run_id / "result.json").read_text()) for r in s.runs}
    assert all(docs[r.run_id]["sweep"]["inputs"] == sw.inputs_digest(base, r.overrides) for r in s.runs)
    assert sw.run_sweep(s, out, workers=1)["ran"] == 0  # nothing changed
    mission.write_text(mission.read_text() + "\n")  # the same items, other bytes: the file changed
    again = sw.run_sweep(load_sweep(p), out, workers=1)
    assert again["ran"] == 1 and again["skipped"] == 1
    base.write_text(base.read_text() + "\nseed: 7\n" if "seed:" not in base.read_text()
                    else base.read_text().replace("seed:", "seed: 7 #", 1))
    assert sw.run_sweep(load_sweep(p), out, workers=1)["ran"] == 2
    # an older result (no inputs recorded) runs again
    victim = out / "runs" / s.runs[0].run_id / "result.json"
    doc = json.loads(victim.read_text())
    del doc["sweep"]["inputs"]
    victim.write_text(json.dumps(doc))
    assert sw.run_sweep(load_sweep(p), out, workers=1)["ran"] == 1
