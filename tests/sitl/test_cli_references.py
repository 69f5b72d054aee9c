"""``runway-sitl references build`` / ``add`` and the cached ``build_reference_bank`` for lockstep runs."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from scenes.truth import runway_truth, sort_corners_lard
from sitl.bridges import scenes as bridge
from sitl.bridges.references import (
    _polygon_px,
    bank_cache_key,
    bank_dir_for,
    bank_range,
    build_reference_bank,
    reference_views,
)
from sitl.bridges.renderer import shared_renderer
from sitl.bridges.video import Mp4Writer
from sitl.cli import main
from sitl.world.setup import prepare
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.references import ReferenceBank
from vision.types import Intrinsics

SIZE = ["--set", "camera.width_px=640", "--set", "camera.height_px=360"]
OVERRIDES = {"camera.width_px": 640, "camera.height_px": 360}


@pytest.fixture(scope="module")
def prep(data_dir):
    return prepare("flight-only", OVERRIDES)


@pytest.fixture(scope="module")
def built(prep, tmp_path_factory):
    out = tmp_path_factory.mktemp("refs") / "bank"
    rc = main(["references", "build", "flight-only", "--count", "12", "--out", str(out), "--quiet", *SIZE])
    assert rc == 0
    return out


def test_build_writes_a_bank_with_truth_polygons_in_vision_order(built, prep):
    m = json.loads((built / "manifest.json").read_text())
    assert len(m["entries"]) == 12 and m["detector"] == "surf" and m["meta"]["airport"] == "EGFD"
    assert m["work_scale"] == 1.0  # 640 px wide frames are detected at full size
    bank = ReferenceBank.load(built)
    views = reference_views(prep.scenario, 12)
    dists = [-v.along_m for v in views]
    assert dists[0] == pytest.approx(2500) and dists[-1] == pytest.approx(400) and dists == sorted(dists)[::-1]
    assert 0 < max(abs(v.cross_m) for v in views) <= 25  # jittered, a little
    sc, world = prep.scenario, prep.world
    airport = bridge.airport_for(world, sc.seed)
    for ref, v in zip(bank.references, views, strict=True):
        assert ref.shape == (360, 640) and (built / "images" / f"{ref.name}.png").is_file()
        s = bridge.state_at(world, v.along_m, v.cross_m, v.height_m, pitch_deg=v.pitch_deg)
        truth = runway_truth(airport.runway, bridge.pose_for(world, s, sc.camera), bridge.intrinsics_for(sc.camera))
        p = ref.polygon
        assert np.allclose(sort_corners_lard(p), truth.corners_px, atol=1e-6)  # the same four corners
        assert p[0, 1] > p[3, 1] and p[1, 1] > p[2, 1]  # near edge below the far edge
        assert p[0, 0] < p[1, 0] and p[3, 0] < p[2, 0]  # left before right
        assert len(ref.keypoints) >= 8
    # more of the runway (and its keypoints) the closer the view
    areas = [cv2.contourArea(r.polygon.astype(np.float32)) for r in bank.references]
    assert areas == sorted(areas)


def test_bank_finds_the_runway_in_a_frame_it_has_not_seen(built, prep):
    sc, world = prep.scenario, prep.world
    s = bridge.state_at(world, -1000, -8, 1100 * math.tan(math.radians(6.3)), pitch_deg=-6, roll_deg=3)
    f = shared_renderer().draw(bridge.airport_for(world, sc.seed), bridge.pose_for(world, s, sc.camera),
                               bridge.intrinsics_for(sc.camera), bridge.weather_for(sc.weather, sc.seed),
                               bridge.camera_model_for(sc.camera, s), seed=99)
    ci = bridge.intrinsics_for(sc.camera)
    pipe = VisionPipeline(PipelineConfig(), ReferenceBank.load(built), Intrinsics(ci.K, np.zeros(5), 640, 360))
    det = pipe.process(np.ascontiguousarray(f.rgb[..., ::-1]))
    assert det.found, det.note
    err = np.abs(det.roi.polygon - _polygon_px(world, sc, s)).max()
    assert err < 4.0, det.roi.polygon


class NoRenderer:
    def draw(self, *a, **k):
        raise AssertionError("the cached bank must not be rendered again")


def test_build_reference_bank_is_cached_by_airport_camera_detector_and_count(prep, tmp_path):
    cache = tmp_path / "cache"
    a = build_reference_bank(prep, count=10, detector="surf", cache_dir=cache)
    assert len(a) == 10 and len([p for p in cache.iterdir() if not p.name.startswith(".")]) == 1
    b = build_reference_bank(prep, count=10, detector="surf", cache_dir=cache, renderer=NoRenderer())
    assert [r.digest for r in b.references] == [r.digest for r in a.references]
    sc, world = prep.scenario, prep.world
    key = bank_cache_key(world, sc, 10, "surf")
    assert (cache / key / "manifest.json").is_file()
    other = prepare("flight-only", {**OVERRIDES, "camera.hfov_deg": 50.0}).scenario
    assert len({key, bank_cache_key(world, sc, 11, "surf"), bank_cache_key(world, sc, 10, "orb"),
                bank_cache_key(world, other, 10, "surf")}) == 4
    # a broken cache entry is rebuilt, not trusted
    (cache / key / "features.npz").write_bytes(b"junk")
    c = build_reference_bank(prep, count=10, detector="surf", cache_dir=cache)
    assert len(c) == 10 and ReferenceBank.load(cache / key).references[0].digest == a.references[0].digest


@pytest.fixture(scope="module")
def video(prep, tmp_path_factory):
    """A short real-looking video: 6 frames on the approach, and the runway polygon of each."""
    sc, world = prep.scenario, prep.world
    path = tmp_path_factory.mktemp("video") / "flight.mp4"
    airport, intr = bridge.airport_for(world, sc.seed), bridge.intrinsics_for(sc.camera)
    polys = []
    with Mp4Writer(path, 640, 360, 10.0) as w:
        for k in range(6):
            s = bridge.state_at(world, -900 + 40 * k, 3.0, (1000 - 40 * k) * math.tan(math.radians(6)), pitch_deg=-6)
            f = shared_renderer().draw(airport, bridge.pose_for(world, s, sc.camera), intr,
                                       bridge.weather_for(sc.weather, sc.seed), bridge.camera_model_for(sc.camera, s))
            w.write(f.rgb, k / 10.0)
            polys.append(_polygon_px(world, sc, s))
    return path, polys


def _roi(p: np.ndarray) -> str:
    return ",".join(f"{v:.2f}" for v in p.reshape(-1))


def test_add_frames_of_a_video_to_a_new_then_existing_bank(video, tmp_path, capsys):
    path, polys = video
    bank_dir = tmp_path / "bank"
    assert main(["references", "add", str(path), "--frame", "1", "--roi", _roi(polys[1]), "--bank", str(bank_dir),
                 "--quiet"]) == 0
    assert main(["references", "add", str(path), "--frame", "4", "--roi", _roi(polys[4]), "--bank", str(bank_dir),
                 "--quiet"]) == 0
    bank = ReferenceBank.load(bank_dir)
    assert [r.name for r in bank.references] == ["flight_f00001", "flight_f00004"]
    assert np.allclose(bank.references[1].polygon, polys[4], atol=0.01)
    assert sorted(p.name for p in (bank_dir / "images").iterdir()) == ["flight_f00001.png", "flight_f00004.png"]
    assert bank.work_scale == 1.0 and bank.detector_name == "surf"
    # the same frame again is refused (one line, exit 2) and the bank is unchanged
    assert main(["references", "add", str(path), "--frame", "4", "--roi", _roi(polys[4]), "--bank",
                 str(bank_dir)]) == 2
    assert "already has a reference" in capsys.readouterr().err
    assert len(ReferenceBank.load(bank_dir)) == 2


@pytest.mark.parametrize("case", ["count", "detector", "scenario", "frame_beyond", "roi_concave", "roi_numbers",
                                  "video_missing", "bank_not_a_bank"])
def test_bad_input_is_one_line_exit_2_nothing_written(case, video, tmp_path, capsys):
    path, polys = video
    out = tmp_path / "out"
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine\n")
    concave = polys[2][[0, 2, 1, 3]]
    args = {
        "count": ["build", "flight-only", "--count", "0", "--out", str(out)],
        "detector": ["build", "flight-only", "--detector", "brisk", "--out", str(out)],
        "scenario": ["build", str(tmp_path / "none.yaml"), "--out", str(out)],
        "frame_beyond": ["add", str(path), "--frame", "99", "--roi", _roi(polys[0]), "--bank", str(out)],
        "roi_concave": ["add", str(path), "--frame", "2", "--roi", _roi(concave), "--bank", str(out)],
        "roi_numbers": ["add", str(path), "--frame", "2", "--roi", "1,2,3,4", "--bank", str(out)],
        "video_missing": ["add", str(tmp_path / "x.mp4"), "--frame", "0", "--roi", _roi(polys[0]), "--bank", str(out)],
        "bank_not_a_bank": ["add", str(path), "--frame", "0", "--roi", _roi(polys[0]), "--bank", str(junk)],
    }[case]
    rc = main(["references", *args])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("runway-sitl: error: "), err
    expected = {"count": "between 1 and 100", "detector": "invalid choice", "scenario": "none.yaml",
                "frame_beyond": "no frame 99", "roi_concave": "not convex", "roi_numbers": "expected 8",
                "video_missing": "does not exist", "bank_not_a_bank": "not a reference bank"}[case]
    assert expected in err, err
    assert not out.exists() and sorted(p.name for p in junk.iterdir()) == ["notes.txt"]


def test_the_scenarios_bank_range_sets_the_views_the_cache_folder_and_the_cli_default(tmp_path):
    near = prepare("flight-only", {**OVERRIDES, "vision.bank_near_m": 150.0, "vision.bank_far_m": 1800.0})
    views = reference_views(near.scenario, 4, *bank_range(near.scenario))
    assert [-v.along_m for v in views] == pytest.approx([1800.0, 1800.0 * (150 / 1800) ** (1 / 3),
                                                         1800.0 * (150 / 1800) ** (2 / 3), 150.0])
    cache = tmp_path / "cache"
    bank = build_reference_bank(near, count=4, detector="orb", cache_dir=cache)
    assert [r.name for r in bank.references][-1] == "ref03_150m"
    assert (bank_dir_for(near, 4, "orb", cache) / "manifest.json").is_file()  # where the run looks for it
    default = prepare("flight-only", OVERRIDES)
    assert bank_dir_for(default, 4, "orb", cache) != bank_dir_for(near, 4, "orb", cache)
    assert bank_range(default.scenario) == (400.0, 2500.0) and bank_range(near.scenario, far_m=900.0) == (150.0, 900.0)
    out = tmp_path / "cli"
    assert main(["references", "build", "flight-only", "--count", "3", "--detector", "orb", "--out", str(out),
                 "--quiet", *SIZE, "--set", "vision.bank_near_m=200", "--set", "vision.bank_far_m=800"]) == 0
    names = [e["name"] for e in json.loads((out / "manifest.json").read_text())["entries"]]
    assert names == ["ref00_800m", "ref01_400m", "ref02_200m"]


def test_a_bank_range_the_wrong_way_round_is_refused_naming_both_fields():
    with pytest.raises(Exception, match=r"bank_near_m \(900.0\) must be less than bank_far_m \(800.0\)"):
        prepare("flight-only", {**OVERRIDES, "vision.bank_near_m": 900.0, "vision.bank_far_m": 800.0})
