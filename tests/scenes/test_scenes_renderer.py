"""Real EGL rendering at small sizes: the image and the ground truth must agree."""

from __future__ import annotations

import numpy as np
import pytest
from scene_runways import EGFD_17, EGHF_05, KSEA_16L

from scenes.geometry import approach_pose, camera_pose_from_aircraft
from scenes.renderer import RendererUnavailable, create_context
from scenes.truth import runway_truth
from scenes.types import (
    Airport,
    CameraIntrinsics,
    CameraModel,
    CameraPose,
    RunwayGeometry,
    SurfaceId,
    Weather,
)

RUNWAY_IDS = (SurfaceId.RUNWAY, SurfaceId.MARKING)


def _srgb_to_linear(rgb: np.ndarray) -> np.ndarray:
    c = rgb.astype(np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _distance_to_line(seg: np.ndarray, u: float, v: float) -> float:
    """Signed perpendicular distance (px) of pixel (u, v) from the line through ``seg``."""
    (u0, v0), (u1, v1) = seg
    d = np.array([u1 - u0, v1 - v0]) / np.hypot(u1 - u0, v1 - v0)
    return float(d[0] * (v - v0) - d[1] * (u - u0))


@pytest.mark.parametrize("msaa", [0, 4])
def test_truth_sideline_matches_id_buffer_edge(renderer, egfd, msaa):
    intr = CameraIntrinsics.from_fov(640, 360, 60.0)
    pose = approach_pose(EGFD_17, 300.0, 3.0, lateral_m=12.0, yaw_offset_deg=1.5, roll_deg=2.0)
    frame = renderer.draw(egfd, pose, intr, Weather(), CameraModel(msaa_samples=msaa), ids=True)
    truth = runway_truth(EGFD_17, pose, intr)
    rwy = np.isin(frame.ids, RUNWAY_IDS)
    # rows crossing both sidelines, clear of the (rolled, so slanted) ends of the pavement
    ends = np.concatenate([truth.left_sideline_px, truth.right_sideline_px])
    far_v = max(truth.left_sideline_px[1, 1], truth.right_sideline_px[1, 1])
    near_v = min(truth.left_sideline_px[0, 1], truth.right_sideline_px[0, 1])
    assert ends[:, 1].max() <= intr.height - 0.5
    rows = [v for v in range(int(far_v) + 2, int(near_v) - 1) if rwy[v].any()]
    assert len(rows) > 20, "the runway should span many rows"
    errors = []
    for v in rows:
        cols = np.flatnonzero(rwy[v])
        errors.append(_distance_to_line(truth.left_sideline_px, cols[0], v))
        errors.append(_distance_to_line(truth.right_sideline_px, cols[-1], v))
    errors = np.abs(errors)
    assert errors.max() <= 1.0, f"worst edge error {errors.max():.2f} px"
    assert errors.mean() <= 0.6  # edge pixel centres sit just inside the line, not a pixel off


def test_fog_contrast_follows_koschmieder(renderer):
    """Runway-vs-grass contrast at distance d scales by exp(-βd) (fixed exposure, no lamps)."""
    rwy = RunwayGeometry("17", "35", 46.0, 2286.0, 0.0, heading_deg=168.0, lighted=False)
    airport = Airport("FOG", rwy, seed=2, buildings=False, trees=False)
    intr = CameraIntrinsics.from_fov(480, 270, 30.0)
    pose = approach_pose(rwy, 900.0, 3.0, aim_along_m=600.0)
    base = dict(auto_exposure=False, sun_elevation_deg=40.0)
    clear = renderer.draw(airport, pose, intr, Weather(visibility_m=1e9, **base), ids=True, depth=True)
    ids = clear.ids
    # a band of rows about 1.5 km away, runway paint excluded
    gx, gy = np.meshgrid((np.arange(480) - intr.cx) / intr.fx, (np.arange(270) - intr.cy) / intr.fy)
    rays = np.sqrt(gx**2 + gy**2 + 1.0)  # distance / depth along each pixel's ray
    dist = clear.depth * rays
    on_rwy = ids == SurfaceId.RUNWAY
    rows = [v for v in range(270) if on_rwy[v].sum() > 8 and 1300 < np.median(dist[v][on_rwy[v]]) < 1700]
    assert len(rows) >= 3

    def contrast(frame):
        lin = _srgb_to_linear(frame.rgb).mean(axis=2)
        c = []
        for v in rows:
            r = np.flatnonzero(ids[v] == SurfaceId.RUNWAY)
            g = np.flatnonzero(ids[v] == SurfaceId.GRASS)
            g = g[(g > r.min() - 40) & (g < r.max() + 40)]
            c.append(lin[v, g].mean() - lin[v, r].mean())
        return np.array(c)

    c0 = contrast(clear)
    assert np.all(c0 > 0.02), "grass should be brighter than asphalt with no fog"
    d = np.array([np.median(dist[v][ids[v] == SurfaceId.RUNWAY]) for v in rows])
    for vis in (4000.0, 8000.0):
        foggy = renderer.draw(airport, pose, intr, Weather(visibility_m=vis, **base))
        ratio = contrast(foggy) / c0
        expected = np.exp(-3.912 / vis * d)
        np.testing.assert_allclose(ratio.mean(), expected.mean(), rtol=0.10)


def test_same_seed_same_bytes(renderer, egfd):
    intr = CameraIntrinsics.from_fov(320, 180, 60.0)
    pose = approach_pose(EGFD_17, 1500.0, 3.0)
    wx = Weather(rain=0.7, snow=0.3, visibility_m=3000.0, overcast=0.8, seed=4)
    model = CameraModel(noise_sigma=3.0, mount="nose", motion_blur_px=3.0)
    a = renderer.draw(egfd, pose, intr, wx, model, seed=11, ids=True, depth=True)
    b = renderer.draw(egfd, pose, intr, wx, model, seed=11, ids=True, depth=True)
    c = renderer.draw(egfd, pose, intr, wx, model, seed=12)
    assert a.rgb.tobytes() == b.rgb.tobytes()
    assert a.ids.tobytes() == b.ids.tobytes() and a.depth.tobytes() == b.depth.tobytes()
    assert a.rgb.tobytes() != c.rgb.tobytes()  # the frame seed moves streaks, flakes and noise


def test_nose_camera_hides_runway_belly_camera_sees_it_whole(renderer, egfd):
    intr = CameraIntrinsics.from_fov(480, 270, 60.0)
    # 4° approach, 800 m out: the nose camera looks along a level body axis, the belly one
    # is tilted down the glide path
    nose_pose = approach_pose(EGFD_17, 800.0, 4.0, pitch_deg=0.0)
    belly_pose = approach_pose(EGFD_17, 800.0, 4.0)
    nose_model, belly_model = CameraModel(mount="nose"), CameraModel(mount="belly")
    nose = renderer.draw(egfd, nose_pose, intr, Weather(), nose_model, ids=True)
    belly = renderer.draw(egfd, belly_pose, intr, Weather(), belly_model, ids=True)
    t_nose = runway_truth(EGFD_17, nose_pose, intr, nose_model)
    t_belly = runway_truth(EGFD_17, belly_pose, intr, belly_model)
    assert (nose.ids == SurfaceId.AIRFRAME).mean() > 0.1
    assert not (belly.ids == SurfaceId.AIRFRAME).any()
    assert t_nose.occluded and t_nose.unoccluded_fraction < t_nose.visible_fraction - 0.02
    assert not t_belly.occluded and t_belly.visible_fraction == pytest.approx(1.0)
    # the threshold itself is behind the nose: no runway pixel at the projected threshold
    (u, v) = t_nose.corners_px[2:].mean(axis=0)
    assert nose.ids[int(round(v)), int(round(u))] == SurfaceId.AIRFRAME
    assert np.isin(belly.ids, RUNWAY_IDS).sum() > np.isin(nose.ids, RUNWAY_IDS).sum()


@pytest.mark.parametrize("rwy", [EGHF_05, RunwayGeometry("09", "27", 18.0, 800.0), KSEA_16L], ids=["30m", "18m", "46m"])
def test_threshold_stripes_visible_on_an_id_row(renderer, rwy):
    from scenes.markings import threshold_stripe_count

    airport = Airport("TST", rwy, seed=3)
    intr = CameraIntrinsics.from_fov(640, 360, 70.0)
    # hovering 45 m above a point 40 m before the threshold, looking down 45°
    pos = rwy.to_enu(np.array(-40.0), np.array(0.0)) + np.array([0.0, 0.0, 45.0])
    pose = camera_pose_from_aircraft(pos, rwy.heading_deg, -45.0, 0.0)
    frame = renderer.draw(airport, pose, intr, Weather(), ids=True)
    # the row through the middle of the stripes (21 m beyond the threshold)
    from scenes.geometry import project_points

    uv, _ = project_points(rwy.to_enu(np.array([21.0]), np.array([0.0])), pose, intr)
    row = frame.ids[int(round(uv[0, 1]))]
    paint = (row == SurfaceId.MARKING).astype(int)
    runs = int(np.sum(np.diff(np.r_[0, paint, 0]) == 1))
    # the stripes, and the two side stripes on a precision runway only (Annex 14 5.2.7; EGHF 05 and
    # the 800 m runway are lit non-precision runways by scenes.runway_class)
    from scenes.runway_class import runway_class_of

    sides = 2 if runway_class_of(rwy) == "precision" else 0
    assert runs == threshold_stripe_count(rwy.width_m) + sides


def test_sky_above_ground_below_and_night_is_dark(renderer, egfd):
    intr = CameraIntrinsics.from_fov(320, 180, 60.0)
    pose = approach_pose(EGFD_17, 3000.0, 3.0)
    day = renderer.draw(egfd, pose, intr, Weather(), ids=True, depth=True)
    assert (day.ids[:40] == SurfaceId.SKY).all() and (day.ids[-20:] != SurfaceId.SKY).all()
    assert np.isinf(day.depth[0]).all() and np.isfinite(day.depth[-1]).all()
    sky = day.rgb[:40].reshape(-1, 3).mean(axis=0)
    assert sky[2] > sky[0]  # blue sky
    night = renderer.draw(egfd, pose, intr, Weather(night=True))
    assert night.rgb.mean() < 0.5 * day.rgb.mean()
    assert night.meta["lights_on"] and night.rgb.max() > 240  # the runway lights shine


def test_bad_inputs_raise_clear_errors(renderer, egfd):
    intr = CameraIntrinsics.from_fov(64, 36, 60.0)
    pose = approach_pose(EGFD_17, 1000.0, 3.0)
    with pytest.raises(TypeError, match="pose"):
        renderer.draw(egfd, np.eye(4), intr)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="intrinsics"):
        renderer.draw(egfd, pose, np.eye(3))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rotation"):
        CameraPose((0.0, 0.0, 10.0), ((1.0, 0.0), (0.0, 1.0)))  # type: ignore[arg-type]


def test_missing_egl_names_the_packages(monkeypatch):
    import moderngl

    def fail(**_kwargs):
        raise Exception("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(RendererUnavailable, match="libegl1 libegl-mesa0 libgl1-mesa-dri"):
        create_context()


@pytest.mark.parametrize(
    ("mount", "msaa", "k1", "distance_m"),
    [("nose", 0, 0.0, 300.0), ("nose", 4, 0.0, 60.0), ("nose", 0, -0.15, 150.0), ("belly", 0, 0.0, 40.0),
     ("belly", 2, 0.0, -300.0), ("nose", 0, 0.0, -600.0)],
)
def test_skipping_hidden_fragments_changes_no_byte(renderer, egfd, mount, msaa, k1, distance_m):
    # The flat layers skip the pixels the nose hides and what lies under the landing runway
    # (depth occluders, early depth test): the image, ids and depth are those of the plain
    # painter's order, bit for bit, on the approach and on the runway itself (negative distance).
    intr = CameraIntrinsics.from_fov(320, 180, 60.0, k1, 0.0)
    if distance_m > 0:
        pose = approach_pose(EGFD_17, distance_m, 3.0, lateral_m=4.0, yaw_offset_deg=1.0, roll_deg=2.0)
    else:
        pose = camera_pose_from_aircraft(EGFD_17.to_enu(np.array(-distance_m), np.array(3.0)) + [0, 0, 2.0],
                                         EGFD_17.heading_deg + 2.0, -4.0, 0.0)
    model = CameraModel(mount=mount, msaa_samples=msaa)
    wx = Weather(night=distance_m == -600.0)  # at night the lights are drawn over the flats too
    frames = {}
    try:
        for occlusion in (False, True):
            renderer.occlusion = occlusion
            frames[occlusion] = renderer.draw(egfd, pose, intr, wx, model, ids=True, depth=True, seed=5)
    finally:
        renderer.occlusion = True
    a, b = frames[False], frames[True]
    assert a.rgb.tobytes() == b.rgb.tobytes()
    assert a.ids.tobytes() == b.ids.tobytes()
    # Lamp sprites write no id or depth: their pixels hold 255 and an undefined depth (what
    # sitl.datasets.edges works around); everywhere else the depth is the same too.
    lamp = a.ids == 255
    assert a.depth[~lamp].tobytes() == b.depth[~lamp].tobytes()
    assert np.isin(a.ids, RUNWAY_IDS).mean() > 0.005  # the runway is in view
