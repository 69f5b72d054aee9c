"""The ``render`` and ``dataset`` subcommands, run in-process through their CLI entry point."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from scenes.geometry import project_points
from scenes.markings import threshold_stripe_count
from scenes.runway_class import runway_class_of
from scenes.types import CameraIntrinsics, CameraPose, SurfaceId
from sitl.bridges import scenes as bridge
from sitl.cli import main
from sitl.world.setup import prepare

# (scenario file text, OurAirports width of the landing runway in m). EGFD uses the shipped
# default scenario (seed 1), so it shares the airport built by the other tests. All three are
# coastal: water off keeps these marking checks on the flat ground they were written for.
AIRPORTS = {
    "EGFD": (None, 151 * 0.3048),
    "EGHF": ("name: eghf\nseed: 1\nairport: EGHF\nrunway: '05'\nscene: {water: 'off'}\n", 98 * 0.3048),
    "KSEA": ("name: ksea\nseed: 1\nairport: KSEA\nrunway: 16L\nscene: {water: 'off'}\n", 150 * 0.3048),
}
STRIPE_PX_M = 0.3  # metres per pixel at the stripes: narrower than the 0.9 m side stripes by 3


def _scenario(icao: str, root, tmp_path) -> str:
    text = AIRPORTS[icao][0]
    if text is None:
        return str(root / "scenarios" / "flight-only.yaml")
    path = tmp_path / f"{icao}.yaml"
    path.write_text(text)
    return str(path)


def _camera(doc: dict) -> tuple[CameraPose, CameraIntrinsics]:
    cam = doc["camera"]
    k = np.array(cam["K"])
    intr = CameraIntrinsics(doc["width_px"], doc["height_px"], k[0, 0], k[1, 1], k[0, 2], k[1, 2])
    return CameraPose.from_arrays(np.array(cam["position_enu_m"]), np.array(cam["rotation_world_from_camera"])), intr


@pytest.mark.parametrize("icao", list(AIRPORTS))
def test_render_counts_the_threshold_stripes_at_1_3_and_6_km(icao, data_dir, root, tmp_path):
    """The stripe count (Annex 14 by width) read off the id buffer of `render` frames far out: a
    camera narrow enough for 0.3 m per pixel at the stripes, aimed at their middle (21 m)."""
    scenario = _scenario(icao, root, tmp_path)
    width_m = AIRPORTS[icao][1]
    airport = bridge.airport_for(prepare(scenario).world, 0)
    rwy = airport.runway
    # and the two side stripes of a precision runway (EGFD 17, KSEA 16L; EGHF 05 is non-precision)
    sides = 2 if runway_class_of(rwy, airport.other_runways) == "precision" else 0
    expected = threshold_stripe_count(width_m) + sides
    for distance in (1000, 3000, 6000):
        w = 2048
        hfov = math.degrees(2 * math.atan(w / 2 * STRIPE_PX_M / distance))
        out, ids = tmp_path / f"{icao}_{distance}.png", tmp_path / f"{icao}_{distance}_ids.png"
        rc = main(["render", scenario, "--distance", str(distance), "--look-at", "21", "--out", str(out),
                   "--ids", str(ids), "--quiet", "--set", "camera.mount=belly", "--set", f"camera.width_px={w}",
                   "--set", "camera.height_px=64", "--set", f"camera.hfov_deg={hfov}"])
        assert rc == 0
        doc = json.loads(out.with_suffix(".truth.json").read_text())
        pose, intr = _camera(doc)
        assert doc["airport"] == icao and doc["truth"]["along_track_distance_m"] == pytest.approx(distance, abs=2)
        id_img = cv2.imread(str(ids), cv2.IMREAD_UNCHANGED)
        rgb = cv2.imread(str(out))
        assert id_img.shape == (64, w) and rgb.shape == (64, w, 3)
        # the row through the middle of the stripes, from the JSON's own camera
        uv, _ = project_points(rwy.to_enu(np.array([21.0]), np.array([0.0])), pose, intr)
        assert uv[0] == pytest.approx([intr.cx, intr.cy], abs=0.05)  # --look-at centred it
        row = id_img[int(round(uv[0, 1]))]
        paint = (row == SurfaceId.MARKING).astype(int)
        runs = int(np.sum(np.diff(np.r_[0, paint, 0]) == 1))
        assert runs == expected, f"{icao} at {distance} m: {runs} painted runs, expected {expected}"
        # the pavement spans the runway's width on that row, at f / range pixels per metre
        range_m = np.linalg.norm(rwy.to_enu(np.array(21.0), np.array(0.0)) - pose.position)
        runway_px = np.isin(row, (SurfaceId.RUNWAY, SurfaceId.MARKING)).sum()
        assert runway_px == pytest.approx(width_m * intr.fx / range_m, abs=1.5)


def test_render_writes_frame_truth_and_ids(data_dir, root, tmp_path):
    out = tmp_path / "f" / "frame.png"
    rc = main(["render", str(root / "scenarios" / "flight-only.yaml"), "--distance", "1500", "--glideslope", "5",
               "--out", str(out), "--ids", str(tmp_path / "f" / "ids.png"), "--quiet",
               "--set", "camera.width_px=320", "--set", "camera.height_px=180"])
    assert rc == 0
    doc = json.loads((tmp_path / "f" / "frame.truth.json").read_text())
    t = doc["truth"]
    assert t["height_above_threshold_m"] == pytest.approx(1600 * math.tan(math.radians(5.0)), abs=0.5)
    assert t["vertical_path_angle_deg"] == pytest.approx(math.degrees(math.atan2(1600 * math.tan(
        math.radians(5.0)), 1500)), abs=0.05)
    assert t["corners_in_front"] and set(t["corners_px"]) == {"A", "B", "C", "D"}
    ids = cv2.imread(str(tmp_path / "f" / "ids.png"), cv2.IMREAD_UNCHANGED)
    assert ids.shape == (180, 320) and ids.max() <= max(SurfaceId)
    # the labelled corners enclose the runway's id pixels (the displaced area widens them at the near end)
    ys, xs = np.nonzero(np.isin(ids, (SurfaceId.RUNWAY, SurfaceId.MARKING)))
    corners = np.array(list(t["corners_px"].values()))
    assert len(xs) > 20
    assert corners[:, 1].min() - 1 <= ys.min() and xs.min() >= corners[:, 0].min() - 3
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == ["frame.png", "frame.truth.json", "ids.png"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["render", "SC", "--distance", "-100", "--out", "OUT/f.png"], "--distance"),
        (["render", "SC", "--distance", "500", "--out", "OUT/f.png", "--set", "airport=ZZZZ"], "unknown airport"),
        (["render", "SC", "--distance", "500", "--out", "OUT/f.jpg"], "must name a .png"),
        (["render", "SC", "--distance", "500", "--height", "-3", "--out", "OUT/f.png"], "--height"),
        (["dataset", "SC", "--count", "3", "--out", "OUT/ds", "--set", "airport=ZZZZ"], "unknown airport"),
        (["dataset", "SC", "--count", "0", "--out", "OUT/ds"], "--count"),
        (["dataset", "SC", "--count", "2", "--format", "coco", "--out", "OUT/ds"], "invalid choice"),
        (["dataset", "SC", "--count", "2", "--weather", "clear,hail", "--out", "OUT/ds"], "hail"),
        (["dataset", "SC", "--count", "2", "--cone", "steep", "--out", "OUT/ds"], "invalid choice"),
        (["dataset", "SC", "--count", "2", "--min-contrast", "1.5", "--out", "OUT/ds"], "--min-contrast"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(argv, message, data_dir, root, tmp_path, capsys):
    argv = [a.replace("SC", str(root / "scenarios" / "flight-only.yaml")).replace("OUT", str(tmp_path / "out"))
            for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("runway-sitl: error: ") and message in err
    assert list(tmp_path.iterdir()) == []


def test_dataset_command_writes_the_dataset(data_dir, root, tmp_path, capsys):
    out = tmp_path / "lard"
    rc = main(["dataset", str(root / "scenarios" / "flight-only.yaml"), "--format", "lard", "--count", "2", "--out",
               str(out), "--seed", "9", "--cone", "glideslope", "--set", "camera.width_px=160", "--set",
               "camera.height_px=96"])
    assert rc == 0 and "2 images" in capsys.readouterr().out
    lines = (out / "lard.csv").read_text().splitlines()
    assert len(lines) == 3 and len(list((out / "images").iterdir())) == 2
    vpa = [float(line.split(";")[16]) for line in lines[1:]]
    assert all(4.0 - 1e-3 <= v <= 10.0 + 1e-3 for v in vpa)
    assert main(["dataset", str(root / "scenarios" / "flight-only.yaml"), "--count", "2", "--out", str(out)]) == 2
    assert "not an empty folder" in capsys.readouterr().err and len(lines) == len(
        (out / "lard.csv").read_text().splitlines())
