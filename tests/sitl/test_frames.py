"""FrameRecorder in a real lockstep run: JSBSim, the autopilot and EGL rendering at 320x180."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes.geometry import project_points
from scenes.truth import runway_corners_enu
from scenes.types import SurfaceId
from sitl.bridges import scenes as bridge
from sitl.bridges.frames import TRUTH_COLUMNS, FrameRecorder, frame_seed, truth_dict
from sitl.bridges.renderer import shared_renderer
from sitl.errors import InputError
from sitl.output.tables import table_from_columns, write_parquet
from sitl.sim.runner import execute
from sitl.world.setup import prepare

SMALL = {"camera.width_px": 320, "camera.height_px": 180, "camera.fps": 5, "limits.max_sim_time_s": 10}


def inside_distance_px(uv: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """(H, W) signed distance (px) of each pixel centre inside the convex quad (negative outside)."""
    h, w = uv.shape[:2]
    centre = quad.mean(axis=0)
    d = np.full((h, w), np.inf)
    for a, b in zip(quad, np.roll(quad, -1, axis=0), strict=True):
        edge = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-edge[1], edge[0]])
        if (centre - a) @ normal < 0:
            normal = -normal  # point it inwards
        d = np.minimum(d, (uv - a) @ normal)
    return d


@pytest.fixture(scope="module")
def recorded(data_dir, root, tmp_path_factory):
    prep = prepare(root / "scenarios" / "flight-only.yaml", SMALL)
    video = tmp_path_factory.mktemp("video") / "camera.mp4"
    rec = FrameRecorder(prep.world, prep.scenario, shared_renderer(), video, keep_frames=True, ids=True)
    heard: list[tuple[float, int, float]] = []
    rec.add_listener(lambda t, frame, truth, state: heard.append((t, frame.rgb.shape[1], truth.slant_distance_m)))
    with rec:
        out = execute(prep, frame_hooks=[rec])
        assert not video.exists()  # staged until the recorder closes
    return prep, rec, heard, out


def test_one_frame_per_camera_tick_with_truth_rows(recorded):
    prep, rec, heard, out = recorded
    assert out.stats.frames == 50 and rec.count == 50  # 10 s at 5 frames/s
    table = rec.truth_table()
    assert tuple(table) == TRUTH_COLUMNS and all(len(v) == 50 for v in table.values())
    np.testing.assert_allclose(np.diff(table["time_s"]), 0.2, atol=1e-9)
    assert table["frame"] == list(range(50))
    along = np.array(table["along_track_distance_m"])
    assert along[0] == pytest.approx(3000.0, abs=5.0) and np.all(np.diff(along) < 0)  # flying in
    # on the 6 deg glide path through the 100 m aim point, as the autopilot flies it
    path = np.degrees(np.arctan2(table["height_above_threshold_m"], along + 100.0))
    assert np.all(np.abs(path - 6.0) < 0.5)
    assert [h[1] for h in heard] == [320] * 50  # the listener saw every frame
    assert [h[2] for h in heard] == pytest.approx(table["slant_distance_m"])
    assert len({frame_seed(1, i) for i in range(50)}) == 50


def test_id_buffer_agrees_with_the_truth(recorded):
    prep, rec, _, _ = recorded
    intr = rec.intrinsics
    uu, vv = np.meshgrid(np.arange(intr.width, dtype=float), np.arange(intr.height, dtype=float))
    uv = np.stack([uu, vv], axis=-1)
    rwy = rec.airport.runway
    for k in range(0, 50, 7):
        frame, truth, state = rec.frames[k], rec.truths[k], rec.states[k]
        corners = truth.corners_px
        assert truth.corners_in_front and truth.visible_fraction == 1.0 and not truth.occluded
        assert np.all((corners >= 0) & (corners <= [intr.width - 1, intr.height - 1]))
        pose = bridge.pose_for(prep.world, state, prep.scenario.camera)
        paved, _ = project_points(runway_corners_enu(rwy, "paved"), pose, intr)
        d = inside_distance_px(uv, paved)
        on_runway = np.isin(frame.ids, (SurfaceId.RUNWAY, SurfaceId.MARKING))
        assert on_runway.sum() >= 40
        # every runway pixel is inside the projected pavement (within the pixel-edge margin) ...
        assert d[on_runway].min() >= -0.75
        # ... and every pixel well inside it shows the runway
        assert on_runway[d >= 0.75].all()
        # the labelled quad (threshold to threshold) is the pavement less the displaced area
        assert inside_distance_px(corners[None], paved).min() >= -1e-6


def test_truth_table_goes_to_parquet_and_json(recorded, tmp_path):
    _, rec, _, _ = recorded
    write_parquet(table_from_columns(rec.truth_table()), tmp_path / "truth.parquet")
    import pyarrow.parquet as pq

    back = pq.read_table(tmp_path / "truth.parquet")
    assert back.num_rows == 50 and back.column_names == list(TRUTH_COLUMNS)
    doc = truth_dict(rec.truths[0])
    assert set(doc["corners_px"]) == {"A", "B", "C", "D"} and doc["left_sideline_px"] is not None
    assert math.isclose(doc["slant_distance_m"], rec.truth_table()["slant_distance_m"][0])


def test_frames_are_reproducible(recorded):
    prep, rec, _, _ = recorded
    again = FrameRecorder(prep.world, prep.scenario, shared_renderer(), keep_frames=True)
    again(0.0, rec.states[0])
    assert again.frames[0].rgb.tobytes() == rec.frames[0].rgb.tobytes()
    assert again.truth_table()["x_A"] == rec.truth_table()["x_A"][:1]


def test_the_mp4_holds_every_frame_at_its_sim_time(recorded):
    import av

    _, rec, _, _ = recorded
    assert rec.video_path.is_file() and not list(rec.video_path.parent.glob(".*"))
    with av.open(str(rec.video_path)) as container:
        frames = list(container.decode(video=0))
    assert len(frames) == 50 and (frames[0].width, frames[0].height) == (320, 180)
    np.testing.assert_allclose([f.time for f in frames], np.array(rec.truth_table()["time_s"]) - rec.truth_table()[
        "time_s"][0], atol=1e-4)
    # the encoded image is the rendered one (H.264 at its default quality: a few grey levels off)
    diff = np.abs(frames[10].to_ndarray(format="rgb24").astype(int) - rec.frames[10].rgb.astype(int))
    assert diff.mean() < 4.0


def test_a_failed_run_leaves_no_video_and_odd_sizes_are_refused(recorded, tmp_path, data_dir, root):
    prep, rec, _, _ = recorded
    path = tmp_path / "failed.mp4"
    with pytest.raises(RuntimeError, match="boom"), FrameRecorder(prep.world, prep.scenario, shared_renderer(),
                                                                   path) as again:
        again(0.0, rec.states[0])
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    odd = prepare(root / "scenarios" / "flight-only.yaml", {**SMALL, "camera.width_px": 321})
    with pytest.raises(InputError, match="camera.width_px"):
        FrameRecorder(odd.world, odd.scenario, shared_renderer(), tmp_path / "odd.mp4")
    assert list(tmp_path.iterdir()) == []
