"""``runway-sitl vision`` on rendered approach frames, as an image folder and as a video, scored
against the renderer's ground truth; the given-RoI protocol without a bank; bad input."""

from __future__ import annotations

import json
import math
import shutil

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from scenes.truth import runway_truth
from sitl.bridges import scenes as bridge
from sitl.bridges.references import _polygon_px, build_reference_bank
from sitl.bridges.renderer import shared_renderer
from sitl.bridges.video import Mp4Writer
from sitl.cli import main
from sitl.world.setup import prepare
from vision.references import ReferenceBank

SIZE = {"camera.width_px": 640, "camera.height_px": 360}
N = 36


def _state(world, k: int):
    """Frame k of a wobbly approach from 1400 m (6 deg path, drifting 6 m right to 2.5 m, 1 deg crab)."""
    d = 1400 - 25 * k
    return bridge.state_at(world, -d, 6 - 0.1 * k, (d + 100) * math.tan(math.radians(6)),
                           pitch_deg=-5.5 + 0.5 * math.sin(k / 5), roll_deg=2 * math.sin(k / 7),
                           heading_deg=world.runway.heading_deg + 1.0)


@pytest.fixture(scope="module")
def approach(data_dir, tmp_path_factory):
    """Rendered frames (BGR), their truth, the runway polygons, and the bank, on disk."""
    prep = prepare("flight-only", SIZE)
    sc, world = prep.scenario, prep.world
    root = tmp_path_factory.mktemp("vision")
    airport = bridge.airport_for(world, sc.seed)
    intr = bridge.intrinsics_for(sc.camera)
    weather = bridge.weather_for(sc.weather, sc.seed)
    frames, truths, polys = [], [], []
    (root / "images").mkdir()
    for k in range(N):
        s = _state(world, k)
        pose = bridge.pose_for(world, s, sc.camera)
        model = bridge.camera_model_for(sc.camera, s)
        f = shared_renderer().draw(airport, pose, intr, weather, model, seed=k)
        bgr = np.ascontiguousarray(f.rgb[..., ::-1])
        frames.append(bgr)
        truths.append(runway_truth(airport.runway, pose, intr, model))
        polys.append(_polygon_px(world, sc, s))
        cv2.imwrite(str(root / "images" / f"frame{k}.png"), bgr)
    with Mp4Writer(root / "approach.mp4", 640, 360, 30.0) as w:
        for k, bgr in enumerate(frames):
            w.write(bgr[..., ::-1], k / 30.0)
    bank_dir = root / "bank"
    bank = build_reference_bank(prep, count=12, cache_dir=root / "cache")
    shutil.copytree(next((root / "cache").iterdir()), bank_dir)
    return {"root": root, "frames": frames, "truths": truths, "polys": polys, "bank": bank_dir, "n_refs": len(bank)}


def _u_at(seg: np.ndarray, v: np.ndarray) -> np.ndarray:
    (u0, v0), (u1, v1) = seg
    return u0 + (v - v0) * (u1 - u0) / (v1 - v0)


def score(out, truths) -> dict:
    """Fraction of frames with both sidelines after the first detection, and the sideline errors
    (px, along the rows of the RoI box) against the truth."""
    t = pq.read_table(out / "detections.parquet").to_pylist()
    assert [r["frame"] for r in t] == list(range(len(truths)))
    found = [r["status"] in ("detecting", "tracking") and r["left_r_px"] is not None and r["right_r_px"] is not None
             for r in t]
    first = found.index(True)
    errs = []
    for r, ok, tr in zip(t, found, truths, strict=True):
        if not ok:
            continue
        v = np.linspace(r["roi_y"], r["roi_y"] + r["roi_h"] - 1, 9)
        for side, seg in (("left", tr.left_sideline_px), ("right", tr.right_sideline_px)):
            th, rr = r[f"{side}_theta_rad"], r[f"{side}_r_px"]
            u = (rr - v * math.sin(th)) / math.cos(th)
            errs.append(np.abs(u - _u_at(seg, v)))
    e = np.concatenate(errs)
    return {"first": first, "found_after_first": sum(found[first:]) / len(found[first:]),
            "median_px": float(np.median(e)), "p95_px": float(np.percentile(e, 95)), "rows": t}


def run_ok(args, capsys) -> str:
    rc = main(["vision", *args, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    return err


def test_image_folder_finds_the_sidelines_within_a_few_px(approach, tmp_path, capsys):
    out = tmp_path / "out"
    run_ok([str(approach["root"] / "images"), "--references", str(approach["bank"]), "--out", str(out)], capsys)
    s = score(out, approach["truths"])
    assert s["first"] <= 2 and s["found_after_first"] >= 0.9, s
    assert s["median_px"] < 2.0 and s["p95_px"] < 3.5, s
    statuses = {r["status"] for r in s["rows"]}
    assert {"detecting", "tracking"} <= statuses  # both the feature stage and CSRT ran
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == N and summary["bad_frames"] == 0 and summary["roi_source"] == "references"
    assert summary["video"]["writer"].startswith("libx264")
    csv_lines = (out / "detections.csv").read_text().splitlines()
    assert len(csv_lines) == N + 1 and csv_lines[0].startswith('"frame","time_s","status"')
    n = 0
    from vision.io import open_frames

    with open_frames(out / "overlay.mp4") as video:
        for _, f in video:
            n += f is not None
    assert n == N


def test_keyframes_flag_reaches_the_pipeline(approach, tmp_path, capsys, monkeypatch):
    """--keyframes turns on RoiConfig.keyframe (behaviour: tests/vision/test_roi.py, test_pipeline.py);
    the run is the same command's, and its re-detections still find the runway."""
    import sitl.offline.vision_replay as vr

    seen = []

    class Recording(vr.VisionPipeline):
        def __init__(self, config, *args, **kwargs):
            seen.append(config.roi.keyframe)
            super().__init__(config, *args, **kwargs)

    monkeypatch.setattr(vr, "VisionPipeline", Recording)
    for flag in ([], ["--keyframes"]):
        out = tmp_path / ("kf" if flag else "plain")
        run_ok([str(approach["root"] / "images"), "--references", str(approach["bank"]), "--out", str(out),
                "--no-video", "--max-frames", "12", *flag], capsys)
    assert seen == [False, True]
    rows = pq.read_table(tmp_path / "kf" / "detections.parquet").to_pylist()
    assert rows[0]["status"] == "detecting" and any(r["status"] == "tracking" for r in rows)


def test_video_file_gives_the_same_quality(approach, tmp_path, capsys):
    out = tmp_path / "out"
    run_ok([str(approach["root"] / "approach.mp4"), "--references", str(approach["bank"]), "--out", str(out),
            "--no-video"], capsys)
    s = score(out, approach["truths"])
    assert s["found_after_first"] >= 0.9 and s["median_px"] < 2.0 and s["p95_px"] < 3.5, s
    assert not (out / "overlay.mp4").exists()
    assert json.loads((out / "summary.json").read_text())["frames"] == N


def test_given_rois_need_no_bank(approach, tmp_path, capsys):
    """The paper's protocol: boxes around the truth polygon per frame (--roi-table), and one fixed box
    over the first frames (--roi); no reference bank, no feature stage."""
    table = tmp_path / "rois.csv"
    lines = ["frame,x,y,w,h"]
    for k, p in enumerate(approach["polys"]):
        (x0, y0), (x1, y1) = p.min(0), p.max(0)
        m = 0.1 * (x1 - x0)
        lines.append(f"{k},{x0 - m:.1f},{y0 - m:.1f},{x1 - x0 + 2 * m:.1f},{y1 - y0 + 2 * m:.1f}")
    table.write_text("\n".join(lines) + "\n")
    out = tmp_path / "table"
    run_ok([str(approach["root"] / "images"), "--roi-table", str(table), "--out", str(out), "--no-video"], capsys)
    s = score(out, approach["truths"])
    assert s["first"] == 0 and s["found_after_first"] == 1.0 and s["median_px"] < 2.0 and s["p95_px"] < 3.5, s
    assert {r["note"] for r in s["rows"]} == {"RoI supplied"} and all(r["ms_detect"] is None for r in s["rows"])

    # a fixed box holding the runway of the first 8 frames
    corners = np.concatenate(approach["polys"][:8])
    (x0, y0), (x1, y1) = corners.min(0) - 4, corners.max(0) + 4
    folder = tmp_path / "first8"
    folder.mkdir()
    for k in range(8):
        shutil.copy(approach["root"] / "images" / f"frame{k}.png", folder / f"frame{k}.png")
    out = tmp_path / "fixed"
    run_ok([str(folder), "--roi", f"{x0:.0f},{y0:.0f},{x1 - x0:.0f},{y1 - y0:.0f}", "--out", str(out)], capsys)
    s = score(out, approach["truths"][:8])
    assert s["found_after_first"] == 1.0 and s["median_px"] < 2.0, s


def test_corrupt_frame_mid_sequence_is_counted_and_coasted(approach, tmp_path, capsys):
    folder = tmp_path / "images"
    shutil.copytree(approach["root"] / "images", folder)
    (folder / "frame12.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))  # a PNG header and nothing else
    out = tmp_path / "out"
    run_ok([str(folder), "--references", str(approach["bank"]), "--out", str(out)], capsys)
    rows = pq.read_table(out / "detections.parquet").to_pylist()
    assert len(rows) == N and rows[12]["status"] == "coasting" and "bad frame" in rows[12]["note"]
    assert rows[12]["left_r_px"] is not None  # the Kalman prediction
    assert rows[-1]["bad_frames"] == 1 and rows[13]["status"] in ("detecting", "tracking")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bad_frames"] == 1 and summary["decode_errors"][0][0] == 12


def _small_bank(approach, tmp_path):
    bank = ReferenceBank.load(approach["bank"])
    imgs = [cv2.resize(cv2.imread(str(approach["bank"] / "images" / f"{r.name}.png")), (320, 180))
            for r in bank.references[-3:]]
    polys = [r.polygon * 0.5 for r in bank.references[-3:]]
    d = tmp_path / "small_bank"
    ReferenceBank.build(imgs, polys, work_scale=1.0).save(d)
    return d


@pytest.mark.parametrize("case", ["missing", "not_video", "empty_bank", "no_bank", "bank_size", "intr_size",
                                  "folder_sizes", "roi_outside", "roi_table_header", "sf_no_model", "sf_bad_model",
                                  "roi_numbers", "sf_blur", "sf_noise_gate", "sf_snap"])
def test_bad_input_is_one_line_exit_2_nothing_written(case, approach, tmp_path, capsys):
    images = str(approach["root"] / "images")
    bank = str(approach["bank"])
    args = {
        "missing": [str(tmp_path / "nope.mp4"), "--references", bank],
        "not_video": [str(tmp_path / "notes.mp4"), "--references", bank],
        "empty_bank": [images, "--references", str(tmp_path / "empty")],
        "no_bank": [images],
        "bank_size": [images, "--references", "SMALL"],
        "intr_size": [images, "--references", bank, "--intrinsics", str(tmp_path / "k.yaml")],
        "folder_sizes": [str(tmp_path / "mixed"), "--references", bank],
        "roi_outside": [images, "--roi", "600,300,100,100"],
        "roi_table_header": [images, "--roi-table", str(tmp_path / "t.csv")],
        "sf_no_model": [images, "--references", bank, "--edges", "sf", "--sf-model", str(tmp_path / "m.yml.gz")],
        "sf_bad_model": [images, "--references", bank, "--edges", "sf", "--sf-model", str(tmp_path / "bad.yml")],
        "roi_numbers": [images, "--roi", "1,2,3"],
        "sf_blur": [images, "--references", bank, "--edges", "sf", "--sf-blur", "-2"],
        "sf_noise_gate": [images, "--references", bank, "--edges", "sf", "--sf-noise-gate", "-1"],
        "sf_snap": [images, "--references", bank, "--edges", "sf", "--sf-snap", "9"],
    }[case]
    (tmp_path / "bad.yml").write_text("%YAML:1.0\n---\noptions: {}\n")
    (tmp_path / "notes.mp4").write_text("not a video\n")
    (tmp_path / "empty").mkdir()
    (tmp_path / "k.yaml").write_text("K: [[500, 0, 639.5], [0, 500, 359.5], [0, 0, 1]]\ndist: [0, 0, 0, 0, 0]\n"
                                     "width: 1280\nheight: 720\n")
    (tmp_path / "t.csv").write_text("frame,a,b\n0,1,2\n")
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    cv2.imwrite(str(mixed / "a0.png"), approach["frames"][0])
    cv2.imwrite(str(mixed / "a1.png"), cv2.resize(approach["frames"][1], (320, 180)))
    if "SMALL" in args:
        args[args.index("SMALL")] = str(_small_bank(approach, tmp_path))
    out = tmp_path / "out"
    rc = main(["vision", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("runway-sitl: error: "), err
    expected = {"missing": "does not exist", "not_video": "cannot open video", "empty_bank": "no manifest.json",
                "no_bank": "--references", "bank_size": "320x180 but the frames are 640x360",
                "intr_size": "1280x720 but the frames are 640x360", "folder_sizes": "a1.png: is 320x180",
                "roi_outside": "not inside the 640x360 frame", "roi_table_header": "needs 'frame'",
                "sf_no_model": "no such file", "sf_bad_model": "--edges",
                "roi_numbers": "expected 4 comma-separated", "sf_blur": "--sf-blur",
                "sf_noise_gate": "--sf-noise-gate: -1.0: sf_noise_gate must be in [0, 50]",
                "sf_snap": "--sf-snap: 9: sf_snap_px must be an integer in [0, 8]"}[case]
    assert expected in err, err
    assert not out.exists()
