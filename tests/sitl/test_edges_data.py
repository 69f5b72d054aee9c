"""Edge training data: deterministic per seed, segmentations are the id buffer cut like the image,
airports held out; and a tiny ``train-edges --quick`` through the CLI writes a model OpenCV runs."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from scenes.types import CameraIntrinsics, CameraModel, SurfaceId
from scenes.types import Weather as SceneWeather
from sitl.bridges import scenes as bridge
from sitl.bridges.renderer import shared_renderer
from sitl.datasets import edges as ED
from sitl.datasets.lard import DatasetConfig, plan
from sitl.errors import InputError
from sitl.world.model import World, runway_from_ourairports
from vision.edges import EdgeConfig, crop_roi
from vision.geometry import polygon_bbox
from vision.sf import inference
from vision.sf.evaluate import boundaries
from vision.sf.model import load_model
from vision.types import Roi

SMALL = ED.EdgeDataConfig(airports=("EGFD",), weather=(("clear", 2), ("night", 2)), seed=5, full_frame_frac=0.25,
                          runways_per_airport=1)


@pytest.fixture(scope="module")
def small() -> list[ED.EdgeSample]:
    return ED.generate(SMALL, shared_renderer())


@pytest.fixture(scope="module")
def night_frame():
    """A night frame (runway lights on) of EGFD 05: image, lit ids, unlit ids, truth corners."""
    world = World(runway_from_ourairports("EGFD", "05"))
    airport = bridge.airport_for(world, 1)
    intr = CameraIntrinsics.from_fov(1280, 720, 60.0)
    im = plan(DatasetConfig(count=1, seed=3, cone=SMALL.cone, weather=("night",)), airport, intr,
              CameraModel(mount="belly"), SceneWeather(), "t")[0]
    r = shared_renderer()
    frame = r.draw(airport, im.pose, intr, im.weather, CameraModel(mount="belly"), ids=True, seed=im.render_seed)
    dark = r.draw(ED.unlit(airport), im.pose, intr, im.weather, CameraModel(mount="belly"), ids=True,
                  seed=im.render_seed)
    return frame.rgb, frame.ids, dark.ids, im.truth.corners_px


def test_generation_is_deterministic_per_seed(small: list[ED.EdgeSample]) -> None:
    again = ED.generate(SMALL, shared_renderer())
    assert [s.manifest() for s in again] == [s.manifest() for s in small]
    assert all(np.array_equal(a.image, b.image) and np.array_equal(a.segmentation, b.segmentation)
               for a, b in zip(small, again, strict=True))
    other = ED.generate(replace(SMALL, seed=10), shared_renderer())  # same runway end, other draws
    assert [s.manifest()["image_sha256"] for s in other] != [s.manifest()["image_sha256"] for s in small]


def test_samples_are_runway_crops_with_surface_labels(small: list[ED.EdgeSample]) -> None:
    assert len(small) >= 3 and {s.weather_class for s in small} == {"clear", "night"}
    valid = {int(v) for v in SurfaceId}
    for s in small:
        assert s.image.dtype == np.uint8 and s.image.shape[2] == 3
        assert s.segmentation.shape == s.image.shape[:2] and s.segmentation.dtype == np.int32
        assert set(np.unique(s.segmentation).tolist()) <= valid  # no light-sprite 255 left
        assert SurfaceId.RUNWAY in s.segmentation and SurfaceId.GRASS in s.segmentation
        assert boundaries(s.segmentation).mean() > 0.005
        if s.kind == "roi":
            assert max(s.image.shape[:2]) <= 256 and min(s.image.shape[:2]) >= ED.MIN_CROP_PX
        else:
            assert max(s.image.shape[:2]) == SMALL.full_frame_px and s.box == (0, 0, 1280, 720)


def test_segmentation_is_the_id_buffer(night_frame) -> None:
    _, ids, dark, _ = night_frame
    assert (ids == SurfaceId.LIGHT).sum() > 50  # the lamps write their own id where they shine
    assert ED.LIGHT_ID not in ids  # their glow no longer leaves 255 (or false SKY) rows
    # unlit, the same pose gives the same ids but under the lamps, and no lamp at all
    assert SurfaceId.LIGHT not in dark
    assert ((dark == ids) | (ids == SurfaceId.LIGHT)).all()
    seg = ED.segmentation_from_ids(dark, merge_markings=False)
    assert np.array_equal(seg, dark.astype(np.int32))  # a clean buffer is the segmentation itself
    merged = ED.segmentation_from_ids(dark, merge_markings=True)
    assert SurfaceId.MARKING in seg and SurfaceId.MARKING not in merged
    assert np.array_equal(merged == SurfaceId.RUNWAY, (seg == SurfaceId.RUNWAY) | (seg == SurfaceId.MARKING))
    # a lit buffer: lamps take the surface around them, unless they are kept as a class
    lit = ED.segmentation_from_ids(ids, merge_markings=False)
    kept = ids != SurfaceId.LIGHT
    assert np.array_equal(lit[kept], ids[kept]) and SurfaceId.LIGHT not in lit
    lamps = ED.segmentation_from_ids(ids, merge_markings=False, relabel=(("LIGHT", "LIGHT"),))
    assert np.array_equal(lamps, ids.astype(np.int32))


def test_furniture_classes_merge_on_request() -> None:
    world = World(runway_from_ourairports("EGFD", "05"))
    airport = replace(bridge.airport_for(world, 1), shoulders=True, lamps=False)  # 46 m wide: to 60 m
    intr = CameraIntrinsics.from_fov(640, 360, 60.0)
    im = plan(DatasetConfig(count=1, seed=3, cone=SMALL.cone, weather=("clear",)), airport, intr,
              CameraModel(mount="belly"), SceneWeather(), "t")[0]
    dark = shared_renderer().draw(airport, im.pose, intr, im.weather, CameraModel(mount="belly"), ids=True).ids
    assert SurfaceId.SHOULDER in dark
    paved = (("SHOULDER", "RUNWAY"), ("PAD", "RUNWAY"), ("TAXIWAY_PAINT", "TAXIWAY"))
    seg = ED.segmentation_from_ids(dark, relabel=paved)
    assert SurfaceId.SHOULDER not in seg and SurfaceId.PAD not in seg
    assert np.array_equal(seg == SurfaceId.RUNWAY, np.isin(dark, (SurfaceId.RUNWAY, SurfaceId.MARKING,
                                                                    SurfaceId.SHOULDER, SurfaceId.PAD)))
    with pytest.raises(InputError, match="relabel"):
        replace(SMALL, relabel=(("SHOULDER", "TARMAC"),))


def _strip() -> np.ndarray:
    """A hand-made id buffer across a shouldered runway, with a pad, its chevron and a lamp fitting:
    grass | shoulder | runway (a paint bar, a lamp) | shoulder | grass, and a pad (chevron) below."""
    row = [SurfaceId.GRASS] * 4 + [SurfaceId.SHOULDER] * 3 + [SurfaceId.RUNWAY] * 3 + [SurfaceId.MARKING] * 2 \
        + [SurfaceId.RUNWAY] * 3 + [SurfaceId.SHOULDER] * 3 + [SurfaceId.GRASS] * 4
    ids = np.array([row] * 12, np.uint8)
    ids[3:5, 8] = SurfaceId.LIGHT
    ids[8:, 4:18] = SurfaceId.PAD
    ids[10, 9:13] = SurfaceId.TAXIWAY_PAINT
    return ids


def test_class_presets_choose_the_boundaries() -> None:
    ids = _strip()
    surface = ED.segmentation_from_ids(ids, *_preset("surface"))
    # the landing surface's outline only: shoulders and the pad are grass, paint and lamp take their surface
    assert set(np.unique(surface)) == {SurfaceId.GRASS, SurfaceId.RUNWAY}
    assert np.array_equal(surface[:8] == SurfaceId.RUNWAY, np.isin(ids[:8], (SurfaceId.RUNWAY, SurfaceId.MARKING,
                                                                           SurfaceId.LIGHT)))
    assert (surface[8:] == SurfaceId.GRASS).all()
    separate = ED.segmentation_from_ids(ids, *_preset("separate"))
    lamp = ids == SurfaceId.LIGHT
    assert np.array_equal(separate[~lamp], ids[~lamp]) and (separate[lamp] == SurfaceId.RUNWAY).all()
    furniture = ED.segmentation_from_ids(ids, *_preset("furniture"))
    assert SurfaceId.MARKING not in furniture and {SurfaceId.SHOULDER, SurfaceId.PAD} <= set(np.unique(furniture))
    # each preset's boundaries contain the coarser one's, and more
    b = {k: boundaries(v) for k, v in (("surface", surface), ("furniture", furniture), ("separate", separate))}
    assert not (b["surface"] & ~b["furniture"]).any() and not (b["furniture"] & ~b["separate"]).any()
    assert b["surface"].sum() < b["furniture"].sum() < b["separate"].sum()
    with pytest.raises(InputError, match="--classes"):
        ED.class_preset("paved")
    with pytest.raises(InputError, match="relabel"):
        replace(SMALL, relabel=(("NEAREST", "RUNWAY"),))  # NEAREST is a target only


def _preset(name: str) -> tuple[bool, tuple[tuple[str, str], ...]]:
    p = ED.class_preset(name)
    return p.merge_markings, p.relabel


def test_classes_and_markings_reach_the_data_config() -> None:
    from sitl.cli.common import options_from
    from sitl.cli.main import build_parser
    from sitl.offline.edge_model import EvalEdgesOptions, TrainEdgesOptions, data_classes

    parser = build_parser()
    t = options_from(parser.parse_args(["train-edges", "--classes", "separate"]), TrainEdgesOptions)
    assert (t.classes, t.markings) == ("separate", None)
    assert data_classes(t.classes, t.markings) == (False, ())
    e = options_from(parser.parse_args(["eval-edges", "--markings", "keep"]), EvalEdgesOptions)
    assert e.classes == ED.DEFAULT_CLASSES == "surface"
    assert data_classes(e.classes, e.markings) == (False, ED.CLASS_PRESETS["surface"].relabel)
    assert data_classes("separate", "merge") == (True, ())
    with pytest.raises(InputError, match="--classes"):
        data_classes("paved", None)
    with pytest.raises(SystemExit):  # argparse: exit 2, the choices named on stderr
        parser.parse_args(["eval-edges", "--classes", "paved"])


def test_roi_crop_cuts_image_and_labels_alike(night_frame) -> None:
    rgb, _, dark, corners = night_frame
    seg = ED.segmentation_from_ids(dark)
    cfg = replace(SMALL, corner_jitter_frac=0.0, margin_frac=(0.12, 0.12))
    got = ED.roi_crop(rgb, seg, corners, np.random.default_rng(0), cfg)
    assert got is not None
    img, sg, box, scale = got
    # exactly what the onboard edge stage would see for this RoI
    poly = np.asarray(corners, float)
    ref = crop_roi(rgb, Roi(poly, polygon_bbox(poly, 1280, 720)), EdgeConfig(margin_frac=0.12))
    assert ref is not None and np.array_equal(img, ref.image) and scale == ref.scale
    x, y, w, h = box
    expect = cv2.resize(seg[y:y + h, x:x + w], None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    assert np.array_equal(sg, expect)
    # the truth corners fall inside the box: the runway is what was cut
    assert (corners[:, 0] >= x).all() and (corners[:, 0] <= x + w).all()
    assert (corners[:, 1] >= y).all() and (corners[:, 1] <= y + h).all()


def test_airports_are_held_out_and_exist() -> None:
    assert ED.held_out(ED.EdgeDataConfig(), ED.eval_config())
    for icao in ED.TRAIN_AIRPORTS + ED.EVAL_AIRPORTS:
        assert ED.runway_ends(icao)
    with pytest.raises(Exception, match="unknown airport"):
        ED.runway_ends("ZZZZ")
    with pytest.raises(Exception, match="weather"):
        ED.EdgeDataConfig(weather=(("hail", 1),))


def _cli(*args: str) -> int:
    # A child process, as a user runs it: training spawns workers and loads the model in OpenCV,
    # which must not share native state (EGL, OpenCV) with the tests run before in this process.
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "sitl.cli", *args], capture_output=True, text=True).returncode


@pytest.mark.slow  # ~50 s: trains a forest and scores it three times (make test-slow)
def test_train_edges_quick_through_the_cli(tmp_path: Path) -> None:
    out = tmp_path / "models" / "sf_quick.yml.gz"
    assert _cli("train-edges", "--quick", "--workers", "1", "--out", str(out), "--quiet", "--classes", "separate") == 0
    meta = json.loads((tmp_path / "models" / "sf_quick.train.json").read_text())
    assert meta["classes"] == "separate" and "--classes separate" in meta["command"]
    assert meta["edges_data"]["merge_markings"] is False and meta["edges_data"]["relabel"] == []
    assert meta["seed"] == 0 and meta["config"]["n_trees"] == 2
    assert meta["edges_data"]["airports"] == ["EGFD"] and not set(meta["eval_airports"]) & {"EGFD"}
    assert len(meta["samples"]) >= 5 and all("seg_sha256" in s for s in meta["samples"])
    model = load_model(out)
    assert model.n_trees == 2 and (model.childs != 0).sum() > 10
    # the file round-trips: numpy inference == OpenCV on it
    img = ED.generate(replace(SMALL, weather=(("clear", 1),), full_frame_frac=0.0), shared_renderer())[0].image
    rgb = img.astype(np.float32) / 255.0
    sed = cv2.ximgproc.createStructuredEdgeDetection(str(out))
    assert np.array_equal(inference.detect_edges(model, rgb), sed.detectEdges(rgb))
    # and eval-edges scores it against Canny on a held-out airport
    res = tmp_path / "results"
    assert _cli("eval-edges", "--quick", "--model", str(out), "--out", str(res), "--frames-per-class", "1",
                "--no-timing", "--quiet") == 0
    rows = list(csv.DictReader((res / "ods_ois.csv").open()))
    assert {r["method"] for r in rows} == {"sf", "canny", "canny_blur", "sf_pipe", "canny_auto", "canny_roi"}
    assert rows[-1]["weather"] == "all"
    assert all(0.0 <= float(r["ods_f"]) <= 1.0 for r in rows) and (res / "pr_curves.png").stat().st_size > 10_000
    doc = json.loads((res / "eval.json").read_text())
    assert doc["eval_airports"] == [ED.EVAL_AIRPORTS[0]] and doc["markings"] == "merge"
    assert doc["classes"] == "surface" and ["SHOULDER", "GRASS"] in doc["relabel"]
    # --trees N scores through our fast path: with the file's own count it gives OpenCV's numbers
    res2 = tmp_path / "results2"
    n = model.options.numberOfTreesToEvaluate
    assert _cli("eval-edges", "--quick", "--model", str(out), "--out", str(res2), "--frames-per-class", "1",
                "--no-timing", "--quiet", "--trees", str(n)) == 0
    assert list(csv.DictReader((res2 / "ods_ois.csv").open())) == rows
    assert _cli("eval-edges", "--quick", "--model", str(out), "--out", str(tmp_path / "r3"), "--trees", "9",
                "--quiet") == 2
    assert _cli("eval-edges", "--quick", "--model", str(out), "--out", str(tmp_path / "r4"), "--augment", "vhs",
                "--quiet") == 2 and not (tmp_path / "r4").exists()
    # bad input: exit 2, nothing written
    assert _cli("eval-edges", "--quick", "--model", str(out), "--out", str(tmp_path / "r5"), "--classes", "paved",
                "--quiet") == 2 and not (tmp_path / "r5").exists()
    bad = tmp_path / "m.txt"
    assert _cli("train-edges", "--quick", "--out", str(bad), "--quiet") == 2 and not bad.exists()


def test_compare_edge_models_on_the_committed_results() -> None:
    import copy
    import importlib.util

    spec = importlib.util.spec_from_file_location("compare_edge_models", Path("tools/compare_edge_models.py"))
    assert spec is not None and spec.loader is not None
    cmp = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cmp)
    doc = json.loads(Path("docs/results/edges/eval.json").read_text())
    same = cmp.compare(doc, doc)
    assert all(r["delta"] == 0 for r in same["rows"]) and same["clean_ok"] and not same["ship"]  # no +rows
    changed = copy.deepcopy(doc)
    for r in changed["rows"]:
        if r["method"] == "sf" and r["weather"] == "all":
            r["ods_f"] -= 0.02
    worse = cmp.compare(doc, changed)
    assert not worse["clean_ok"] and worse["clean_all_delta"] == pytest.approx(-0.02)
    assert "| all |" in cmp.markdown(worse)
    changed["samples"] = changed["samples"][1:]
    with pytest.raises(ValueError, match="same held-out"):
        cmp.compare(doc, changed)
