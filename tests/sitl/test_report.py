"""sitl.evaluation.report and the ``report`` subcommand on a tiny real sweep (three JSBSim runs of the default
scenario), and on a run folder given detections and ground truth tables."""

from __future__ import annotations

import base64
import json
import math
import re
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from sitl.bridges.frames import TRUTH_COLUMNS
from sitl.cli import main
from sitl.cli import main as sitl_main
from sitl.config.scenario import load_scenario
from sitl.errors import InputError
from sitl.evaluation import metrics as mx
from sitl.evaluation import report as rp
from vision.types import Detection, Line, Sideline, Status

GLIDESLOPES = (4, 6, 8)
LEFT = ((500.0, 700.0), (620.0, 300.0))
RIGHT = ((780.0, 700.0), (660.0, 300.0))
CENTRE = ((640.0, 700.0), (640.0, 300.0))


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory: pytest.TempPathFactory, root: Path) -> Path:
    tmp = tmp_path_factory.mktemp("report")
    (tmp / "tiny.yaml").write_text(
        f"name: tiny\nbase: {root / 'scenarios' / 'flight-only.yaml'}\n"
        f"axes:\n  approach.glideslope_deg: {list(GLIDESLOPES)}\n"
    )
    out = tmp / "sweep"
    assert sitl_main(["sweep", str(tmp / "tiny.yaml"), "--out", str(out), "--quiet"]) == 0
    return out


def _images(page: str) -> dict[str, bytes]:
    return {alt: base64.b64decode(data)
            for alt, data in re.findall(r'<img alt="([^"]*)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)}


def _section(page: str, title: str) -> str:
    start = page.index(f">{title}</h2>")
    nxt = page.find("<h2", start)
    return page[start:nxt if nxt >= 0 else None]


def test_report_of_a_real_sweep(sweep_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    assert main(["report", str(sweep_dir), "--out", str(out), "--quiet"]) == 0
    page = (out / "report.html").read_text()
    images = _images(page)
    assert images["touchdown dispersion on the runway"][:8] == b"\x89PNG\r\n\x1a\n"
    assert "decision outcomes per condition" in images
    # Self-contained: nothing fetched from elsewhere.
    assert not re.search(r'(src|href)="(?!data:|#)', page) and "<script" not in page and "<link" not in page
    records = [json.loads(p.read_text()) for p in sorted(sweep_dir.glob("runs/*/result.json"))]
    assert len(records) == 3
    runs = _section(page, "Runs")
    for folder in sorted(sweep_dir.glob("runs/*")):
        assert f"<td>{folder.name}</td>" in runs
    for g in GLIDESLOPES:
        assert f"glideslope_deg={g}" in runs
    # The touchdown numbers on the page are the runs' own.
    for rec in records:
        assert f"<td>{rec['touchdown']['along_track_m']:.1f}</td>" in runs
    # No detections in these runs: the vision sections say so, they are not drawn.
    for title in ("Sideline accuracy and F1 per scenario class and edge detector", "Per-stage timing",
                  "Accuracy against glideslope, nose and belly cameras",
                  "Processing time and accuracy against the number of reference images"):
        assert rp.NO_DATA in _section(page, title)
        assert "<img" not in _section(page, title)
    assert rp.NO_DATA not in _section(page, "Touchdown dispersion")
    saved = json.loads((out / "metrics.json").read_text())
    assert sorted(r["flight"]["touchdown_along_m"] for r in saved["runs"]) == sorted(
        r["touchdown"]["along_track_m"] for r in records)
    assert all(r["vision"] is None and r["settings"]["mount"] == "nose" for r in saved["runs"])
    assert all(r["settings"]["edge_detector"] is None for r in saved["runs"])  # vision off in these runs
    assert {r["settings"]["glideslope_deg"] for r in saved["runs"]} == set(map(float, GLIDESLOPES))


def _line(p0: tuple[float, float], p1: tuple[float, float], shift: float = 0.0) -> Line:
    a = math.atan2(p1[1] - p0[1], p1[0] - p0[0]) + math.pi / 2
    return Line.canonical(p0[0] * math.cos(a) + p0[1] * math.sin(a) + shift, a)


def _vision_run(sweep_dir: Path, dest: Path) -> tuple[Path, dict, dict]:
    """A run folder (single-run layout) with detections and truth: 6 frames, the runway in view
    from frame 1; frame 0 is a false detection; frame 5's left sideline is 40 px off."""
    dest.mkdir(parents=True)
    record = json.loads(next(iter(sorted(sweep_dir.glob("runs/*/result.json")))).read_text())
    record.pop("sweep")
    result = record | {"vision": {"decision": {"action": "land", "height_m": 30.0}},
                                 "camera": {"width_px": 1280, "height_px": 720}}
    (dest / "result.json").write_text(json.dumps(result))
    scenario = load_scenario("flight-only", {"vision.enabled": True, "vision.edges": "sf", "vision.references": 6})
    (dest / "scenario.yaml").write_text(yaml.safe_dump(scenario.model_dump(mode="json")))
    n = 6
    truth: dict[str, list] = {c: [math.nan] * n for c in TRUTH_COLUMNS}
    for i in range(n):
        truth["frame"][i], truth["time_s"][i] = i, i / 30
        truth["visible_fraction"][i] = 0.0 if i == 0 else 0.9
        truth["cross_track_m"][i] = 0.5
        truth["along_track_distance_m"][i] = 500.0 - 50.0 * i
        truth["occluded"][i] = truth["corners_in_front"][i] = False
        if i:
            segs = (("left_sideline", LEFT), ("right_sideline", RIGHT), ("centreline", CENTRE))
            for seg, ((u0, v0), (u1, v1)) in segs:
                for end, val in zip(("u0", "v0", "u1", "v1"), (u0, v0, u1, v1), strict=True):
                    truth[f"{seg}_{end}"][i] = val
    rows = [Detection(i, Status.TRACKING, 0.9, left=Sideline(_line(*LEFT, 40.0 if i == 5 else 0.0)),
                      right=Sideline(_line(*RIGHT)), lateral_offset_m=0.7,
                      timings_ms={"edges": 3.0 + i, "lines": 1.0, "total": 10.0 + i}).as_record() for i in range(n)]
    det = {k: [r.get(k) for r in rows] for k in rows[0]}
    pq.write_table(pa.table(truth), dest / "truth.parquet")
    pq.write_table(pa.table(det), dest / "detections.parquet")
    return dest, det, truth


def test_report_with_detections_and_truth(sweep_dir: Path, tmp_path: Path) -> None:
    run, det, truth = _vision_run(sweep_dir, tmp_path / "run")
    page = rp.build_report(run, tmp_path / "rep").read_text()
    expected = mx.vision_metrics(det, truth, 1280, 720)
    assert expected["accuracy_pct"] == pytest.approx(100.0 * 9 / 12)  # 2 false + 1 off, of 12 predictions
    saved = json.loads((tmp_path / "rep" / "metrics.json").read_text())["runs"]
    assert len(saved) == 1
    v = saved[0]["vision"]
    assert v["accuracy_pct"] == pytest.approx(expected["accuracy_pct"])
    assert v["false_detections"] == 1 and v["cross_track_err_m"]["mean"] == pytest.approx(0.2)
    s = saved[0]["settings"]
    assert (s["edge_detector"], s["n_references"], s["mount"], s["condition"]) == ("sf", 6, "nose", "clear")
    assert s["source"] == "scenario.yaml" and saved[0]["flight"]["vision_decision"] == "land"
    images = _images(page)
    for alt in ("accuracy and F1 per class", "accuracy against glideslope", "time and accuracy against references",
                "per-stage timing", "touchdown dispersion on the runway"):
        assert images[alt][:4] == b"\x89PNG", alt
    assert rp.NO_DATA not in page
    timing = _section(page, "Per-stage timing")
    assert "<td>edges</td><td>6</td><td>5.50</td>" in timing  # median of 3..8 ms
    assert f"<td>{expected['accuracy_pct']:.1f}</td>" in _section(page, "Runs")
    # 500-300 m: frames 0-4 (frame 0 a false detection); 250 m: frame 5, its left sideline 40 px off
    by = _section(page, "Sidelines by distance before the threshold")
    assert "<th>0-300 m</th><th>300-600 m</th>" in by and "<td>1 / 2 / 2</td><td>8 / 10 / 8</td>" in by, by
    assert "## Sidelines by distance before the threshold" in (tmp_path / "rep" / "tables.md").read_text()


def test_detections_without_truth_are_noted_not_scored(sweep_dir: Path, tmp_path: Path) -> None:
    run, _, _ = _vision_run(sweep_dir, tmp_path / "run")
    (run / "truth.parquet").unlink()
    page = rp.build_report(run, tmp_path / "rep").read_text()
    assert "detections without ground truth" in page
    assert rp.NO_DATA in _section(page, "Vision metrics per run")


def test_broken_vision_table_is_noted_not_fatal(sweep_dir: Path, tmp_path: Path) -> None:
    run, _, truth = _vision_run(sweep_dir, tmp_path / "run")
    del truth["frame"]
    pq.write_table(pa.table(truth), run / "truth.parquet")
    page = rp.build_report(run, tmp_path / "rep").read_text()
    assert "vision tables not scored: ValueError: truth table lacks column(s) frame" in page
    assert rp.NO_DATA in _section(page, "Vision metrics per run")
    assert "touchdown dispersion on the runway" in _images(page)


def test_failed_report_leaves_the_old_one(sweep_dir: Path, tmp_path: Path) -> None:
    copy = tmp_path / "sweep"
    shutil.copytree(sweep_dir, copy)
    out = tmp_path / "rep"
    rp.build_report(copy, out)
    before = (out / "report.html").read_bytes()
    next(iter(copy.glob("runs/*/result.json"))).write_text("{ not json")
    with pytest.raises(InputError, match="not valid JSON"):
        rp.build_report(copy, out)
    assert (out / "report.html").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "report.html", "tables.md"]  # no temporaries


def test_bad_input_exits_2_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty"), "--out", str(tmp_path / "rep")]) == 2
    assert "neither a run folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "nowhere"), "--out", str(tmp_path / "rep")]) == 2
    assert not (tmp_path / "rep").exists()


def test_bad_tolerance_exits_2(sweep_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(sweep_dir), "--out", str(tmp_path / "rep"), "--tol-px", "0"]) == 2
    assert "Tolerance.px" in capsys.readouterr().err
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize(("weather", "expected"), [
    ({}, None), ({"weather.rain": 0.0}, "clear"), ({"weather.rain": 0.4}, "rain"), ({"weather.night": True}, "night"),
    ({"weather.visibility_m": 800.0}, "fog"), ({"weather.snow": 0.2, "weather.rain": 0.3}, "snow"),
    ({"weather.sun_elevation_deg": 3.0}, "dusk"), ({"weather.sun_elevation_deg": 0.0}, "dusk"),
])
def test_weather_class(weather: dict, expected: str | None) -> None:
    assert rp.weather_class(weather) == expected
