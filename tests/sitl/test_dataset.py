"""LARD-style dataset generation: cone sampling, rendering, the CSV, reproducibility, atomicity."""

from __future__ import annotations

import csv
import math

import cv2
import numpy as np
import pytest

from scenes.geometry import camera_pose_from_aircraft
from scenes.lard import camera_attitude_deg
from scenes.truth import runway_corners_enu
from sitl.bridges import scenes as bridge
from sitl.bridges.renderer import shared_renderer
from sitl.datasets.lard import ApproachCone, DatasetConfig, generate, plan, whole_runway_in_view
from sitl.errors import InputError
from sitl.world.setup import prepare

# Typed out from LARD's data/infos.md, not imported: the test must catch a drifting header.
LARD_HEADER = (
    "image;height;width;type;original_dataset;scenario;airport;runway;time_to_landing;weather;night;time;"
    "slant_distance;along_track_distance;height_above_runway;lateral_path_angle;vertical_path_angle;yaw;pitch;"
    "roll;x_A;y_A;x_B;y_B;x_C;y_C;x_D;y_D"
)
SMALL = {"camera.width_px": 256, "camera.height_px": 144}


@pytest.fixture(scope="module")
def prep(data_dir, root):
    return prepare(root / "scenarios" / "flight-only.yaml", SMALL)


def _rows(path):
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh, delimiter=";"))


def test_images_and_a_lard_csv_whose_corners_reproject(prep, tmp_path):
    out = tmp_path / "egfd"
    cfg = DatasetConfig(count=4, seed=11, weather=("clear", "night"))
    res = generate(prep.world, prep.scenario, cfg, out, shared_renderer())
    text = (out / "egfd.csv").read_text(encoding="utf-8")
    assert text.splitlines()[0] == LARD_HEADER and res.images == 4
    rows = _rows(out / "egfd.csv")
    assert len(rows) == 4 and sorted(p.name for p in (out / "images").iterdir()) == sorted(
        r["image"].split("/")[1] for r in rows)
    assert {r["weather"] for r in rows} <= {"", "night"} and all(r["night"] == ("1" if r["weather"] else "0")
                                                                  for r in rows)
    airport = bridge.airport_for(prep.world, prep.scenario.seed)
    corners_enu = runway_corners_enu(airport.runway, "thresholds")
    intr = bridge.intrinsics_for(prep.scenario.camera)
    for r in rows:
        img = cv2.imread(str(out / r["image"]))
        assert img.shape == (int(r["height"]), int(r["width"]), 3) == (144, 256, 3)
        assert img.std() > 5  # an image, not a blank
        # rebuild the camera from the label columns alone (LARD conventions) and project with OpenCV
        along = float(r["along_track_distance"]) * 1852.0
        cross = along * math.tan(math.radians(float(r["lateral_path_angle"])))
        height = along * math.tan(math.radians(float(r["vertical_path_angle"])))
        pos = airport.runway.to_enu(np.array(-along), np.array(cross)) + [0.0, 0.0, height]
        heading, pitch, roll = float(r["yaw"]) + 180.0, float(r["pitch"]) - 90.0, -float(r["roll"])
        pose = camera_pose_from_aircraft(pos, heading, pitch, roll)
        rvec, _ = cv2.Rodrigues(pose.R.T)
        uv, _ = cv2.projectPoints(corners_enu, rvec, -pose.R.T @ pose.position, intr.K, intr.dist_coeffs)
        uv = uv.reshape(4, 2)
        uv = uv[np.lexsort((uv[:, 0], uv[:, 1]))]  # LARD: by y, then x
        labelled = np.array([[float(r[f"x_{c}"]), float(r[f"y_{c}"])] for c in "ABCD"])
        # the CSV rounds distances to 1e-4 NM (0.09 m) and angles to 1e-3 deg
        np.testing.assert_allclose(labelled, uv, atol=0.05)
        assert np.all((labelled >= 0) & (labelled <= [255, 143]))


def test_same_seed_same_bytes_other_seed_other_bytes(prep, tmp_path):
    cfg = DatasetConfig(count=3, seed=5, weather=("rain", "fog"))
    a = generate(prep.world, prep.scenario, cfg, tmp_path / "a", shared_renderer())
    b = generate(prep.world, prep.scenario, cfg, tmp_path / "b", shared_renderer())
    assert (tmp_path / "a" / "a.csv").read_bytes() == (tmp_path / "b" / "b.csv").read_bytes()
    for name in (tmp_path / "a" / "images").iterdir():
        assert name.read_bytes() == (tmp_path / "b" / "images" / name.name).read_bytes()
    c = generate(prep.world, prep.scenario, DatasetConfig(count=3, seed=6, weather=("rain", "fog")),
                 tmp_path / "a2", shared_renderer())
    assert a.csv_path.read_bytes().replace(b"a2", b"a") != c.csv_path.read_bytes()
    assert b.images == c.images == 3


@pytest.mark.parametrize("cone", [ApproachCone(), ApproachCone.glideslope()], ids=["lard", "glideslope"])
def test_cone_samples_stay_inside_the_cone_and_fill_it(prep, cone):
    airport = bridge.airport_for(prep.world, 0)
    intr = bridge.intrinsics_for(prep.scenario.camera)
    model = bridge.camera_model_for(prep.scenario.camera)
    images = plan(DatasetConfig(count=150, seed=2, cone=cone), airport, intr,
                  type(model)(mount="belly"), bridge.weather_for(prep.scenario.weather, 0), "T")
    along = np.array([im.truth.along_track_distance_m for im in images]) / 1852.0
    vert = np.array([im.truth.vertical_path_angle_deg for im in images])
    lat = np.array([im.truth.lateral_path_angle_deg for im in images])
    att = np.array([camera_attitude_deg(im.pose) for im in images])
    yaw = (att[:, 0] - airport.runway.heading_deg + 180.0) % 360.0 - 180.0
    for values, (lo, hi) in ((along, cone.along_track_nm), (vert, cone.vertical_path_angle_deg),
                             (lat, cone.lateral_path_angle_deg), (yaw, cone.yaw_deg),
                             (att[:, 1], cone.pitch_deg), (att[:, 2], cone.roll_deg)):
        assert values.min() >= lo - 1e-6 and values.max() <= hi + 1e-6
        assert values.min() < lo + 0.25 * (hi - lo) and values.max() > hi - 0.25 * (hi - lo)  # spread over it
    assert all(whole_runway_in_view(im.truth, intr) for im in images)


def test_pose_attitude_round_trips_at_any_pitch():
    pose = camera_pose_from_aircraft(np.zeros(3), 171.0, -8.0, 10.0)
    assert camera_attitude_deg(pose) == pytest.approx((171.0, -8.0, 10.0), abs=1e-9)


def test_fog_never_hides_the_runway_completely(prep):
    airport = bridge.airport_for(prep.world, 0)
    intr = bridge.intrinsics_for(prep.scenario.camera)
    images = plan(DatasetConfig(count=40, seed=4, weather=("fog",)), airport, intr, bridge.camera_model_for(
        prep.scenario.camera), bridge.weather_for(prep.scenario.weather, 0), "T")
    contrast = np.array([math.exp(-im.weather.beta_per_m * im.truth.slant_distance_m) for im in images])
    assert contrast.min() >= 0.05 - 1e-9
    assert min(im.weather.visibility_m for im in images) < 5000.0  # still foggy when close


def test_bad_settings_and_used_folders_write_nothing(prep, tmp_path):
    used = tmp_path / "used"
    used.mkdir()
    (used / "keep.txt").write_text("mine")
    with pytest.raises(InputError, match="not an empty folder"):
        generate(prep.world, prep.scenario, DatasetConfig(count=1), used, shared_renderer())
    assert [p.name for p in used.iterdir()] == ["keep.txt"]
    for cfg, match in ((DatasetConfig(count=1, weather=("hail",)), "unknown weather class 'hail'"),
                       (DatasetConfig(count=0), "--count"), (DatasetConfig(count=1, format="coco"), "unknown format")):
        with pytest.raises(InputError, match=match):
            generate(prep.world, prep.scenario, cfg, tmp_path / "new", shared_renderer())
    narrow = prepare(prep.source, {**SMALL, "camera.hfov_deg": 6.0})  # cannot hold a whole runway close in
    with pytest.raises(InputError, match="no pose"):
        generate(narrow.world, narrow.scenario, DatasetConfig(count=2, seed=1, cone=ApproachCone(
            along_track_nm=(0.08, 0.1))), tmp_path / "new", shared_renderer())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["used"]  # no output, no staging left behind


def test_overwrite_replaces_a_dataset(prep, tmp_path):
    out = tmp_path / "ds"
    generate(prep.world, prep.scenario, DatasetConfig(count=2, seed=1), out, shared_renderer())
    generate(prep.world, prep.scenario, DatasetConfig(count=1, seed=1), out, shared_renderer(), overwrite=True)
    assert len(list((out / "images").iterdir())) == 1 and len(_rows(out / "ds.csv")) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]
