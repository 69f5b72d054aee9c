"""The bridge from the hall's world and scenario to scenes' types."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot_stub.geo import EnuFrame
from scenes.geometry import project_points
from scenes.types import CameraPose
from sitl.bridges import scenes as bridge
from sitl.bridges.camera import MOUNT_OFFSETS_M, Mount, camera_pose_enu
from sitl.config.scenario import Camera, Weather
from sitl.world import runway_data as data
from sitl.world.model import World, runway_from_ourairports


@pytest.fixture(scope="module")
def egfd(data_dir) -> World:
    return World(runway_from_ourairports("EGFD", "17"))


def _record(icao: str, ident: str) -> data.RunwayRecord:
    return next(r for r in data.airport_runways(icao) if ident in (r.low.ident, r.high.ident))


def test_egfd_landing_runway_from_the_data(egfd):
    airport = bridge.airport_for(egfd, seed=3)
    rwy = airport.runway
    assert airport.icao == "EGFD" and airport.seed == 3
    assert rwy.threshold_enu_m == (0.0, 0.0, 0.0)
    assert (rwy.designator, rwy.opposite_designator) == ("17", "35")
    assert rwy.heading_deg == pytest.approx(egfd.runway.heading_deg)
    assert rwy.length_m == pytest.approx(7500 * 0.3048) and rwy.width_m == pytest.approx(151 * 0.3048)
    assert rwy.displaced_threshold_m == pytest.approx(311 * 0.3048)  # 17's own displacement
    assert rwy.opposite_displaced_threshold_m == 0.0  # 35 has none in the data
    assert rwy.lighted and rwy.surface == "asphalt"
    # the paved start lies at the physical runway end of the data
    end = _record("EGFD", "17").high if _record("EGFD", "17").high.ident == "17" else _record("EGFD", "17").low
    start = rwy.to_enu(np.array(-rwy.displaced_threshold_m), np.array(0.0))
    expected = egfd.enu.to_enu(end.lat_deg, end.lon_deg, egfd.runway.elevation_m)
    assert np.hypot(*(start[:2] - expected[:2])) < 0.5


def test_egfd_other_runways_sit_where_the_data_puts_them(egfd):
    airport = bridge.airport_for(egfd, seed=0)
    others = {frozenset((r.designator, r.opposite_designator)): r for r in airport.other_runways}
    assert set(others) == {frozenset(("05", "23")), frozenset(("15", "33"))}
    rec = _record("EGFD", "05")
    rwy = others[frozenset(("05", "23"))]
    ends = {e.ident: egfd.enu.to_enu(e.lat_deg, e.lon_deg, egfd.runway.elevation_m) for e in (rec.low, rec.high)}
    # it lands in the direction nearer 17's heading (169.8 deg): 23 (228.7) rather than 05 (48.7)
    assert rwy.designator == "23"
    thr = np.asarray(rwy.threshold_enu_m)
    assert thr[2] == 0.0
    assert np.hypot(*(thr[:2] - ends["23"][:2])) < 1.0  # no displacement on 23
    d = ends["05"][:2] - ends["23"][:2]
    assert rwy.heading_deg == pytest.approx(math.degrees(math.atan2(d[0], d[1])) % 360.0, abs=1e-6)
    # the far threshold (05) lies on the line through the data's end, the along error being
    # the data's own disagreement between length_ft and the coordinates (3.8 m here)
    far = rwy.to_enu(np.array(rwy.landing_distance_available_m), np.array(0.0))[:2]
    rel = far - ends["05"][:2]
    assert abs(rel @ rwy.right_enu[:2]) < 1e-6
    assert abs(rel @ rwy.axis_enu[:2]) <= abs(rwy.length_m - np.hypot(*d)) + 0.01
    assert not rwy.lighted  # 05/23 is unlit in the data


def test_a_second_frame_places_other_runways_the_same_way(data_dir):
    # KSEA 16L: 16C is 226 m west (0.003 deg of longitude at 47.46 N) with the same threshold latitude
    world = World(runway_from_ourairports("KSEA", "16L"))
    airport = bridge.airport_for(world, 0)
    assert airport.runway.surface == "concrete"  # PEM
    c = next(r for r in airport.other_runways if r.designator == "16C")
    frame = EnuFrame(47.463799, -122.307999, 0.0)
    expected = frame.to_enu(47.463799, -122.310997, 0.0)
    assert np.asarray(c.threshold_enu_m)[:2] == pytest.approx(expected[:2], abs=1.0)
    assert c.heading_deg == pytest.approx(180.0, abs=0.01)
    assert {r.designator for r in airport.other_runways} == {"16C", "16R"}


def test_the_bank_meta_carries_the_layout_the_decision_reads(data_dir):
    from sitl.bridges.references import layout_meta
    from vision.layout import RunwayLayout

    world = World(runway_from_ourairports("KSEA", "16L"))
    lay = RunwayLayout.from_meta(layout_meta(world), "KSEA 16L")
    nb = {n.designator: n for n in lay.neighbours}
    assert set(nb) == {"16C", "16R"}
    assert nb["16C"].lateral_offset_m == pytest.approx(226.0, abs=2.0)  # landing south: west is right
    assert nb["16R"].lateral_offset_m > nb["16C"].lateral_offset_m + 400
    assert abs(nb["16C"].along_offset_m) < 5 and abs(nb["16C"].heading_deg_relative) < 0.1
    # GNSS at 16C's threshold is its lateral offset from 16L's centreline
    c = next(r for r in bridge.other_runways(world) if r.designator == "16C")
    lat, lon, _ = world.enu.to_geodetic(np.asarray(c.threshold_enu_m))
    assert lay.lateral_offset_m(lat, lon) == pytest.approx(nb["16C"].lateral_offset_m, abs=0.5)


def test_closed_runways_are_left_out_and_surfaces_restyled(data_dir):
    world = World(runway_from_ourairports("EGHF", "05"))
    assert bridge.airport_for(world, 0).other_runways == ()  # 10/28 and 16/34 are closed
    assert bridge.airport_for(world, 0, "worn").runway.surface == "asphalt-worn"
    assert bridge.scene_surface("concrete", "worn") == "concrete-patched"
    assert bridge.scene_surface("grass") == "grass"  # unpaved: no paint (was the paved grass-edge look)
    assert bridge.scene_surface("grass", "grass-edge") == "grass-edge"
    assert bridge.scene_surface("asphalt", "concrete") == "concrete"
    assert bridge.marking_designator("N", 92.0) == "09" and bridge.marking_designator("9l", 90.0) == "09L"


def test_runway_geometry_scenarios_have_no_other_runways(root):
    from sitl.world.setup import prepare

    prep = prepare(root / "scenarios" / "flight-only.yaml", {"airport": None, "runway": None, "runway_geometry": {
        "threshold_lat_deg": 52.8, "threshold_lon_deg": -4.1, "heading_deg": 90.0}})
    airport = bridge.airport_for(prep.world, 0)
    assert airport.other_runways == () and airport.runway.width_m == 30.0 and airport.runway.heading_deg == 90.0


def test_camera_and_weather_mapping():
    cam = Camera(width_px=640, height_px=360, hfov_deg=90.0, k1=-0.1, msaa=4, noise_sigma=2.0)
    intr = bridge.intrinsics_for(cam)
    assert intr.fx == pytest.approx(320.0) and (intr.cx, intr.cy) == (319.5, 179.5) and intr.k1 == -0.1
    model = bridge.camera_model_for(cam)
    assert (model.mount, model.msaa_samples, model.noise_sigma, model.nose_top_deg) == ("nose", 4, 2.0, 3.5)
    w = bridge.weather_for(Weather(runway_surface="snow-edges", visibility_m=800.0, night=True), seed=5)
    assert w.snow_cover == bridge.SNOW_EDGES_COVER and w.visibility_m == 800.0 and w.night and w.seed == 5
    assert bridge.weather_for(Weather(runway_surface="snow-edges", snow_cover=0.1), 0).snow_cover == 0.1
    assert bridge.weather_for(Weather(runway_surface="wet"), 0).is_wet
    assert not bridge.weather_for(Weather(), 0).is_wet


def test_belly_mount_gets_its_own_offset_unless_one_is_given():
    assert bridge.mount_for(Camera()).offset_body_m == (1.5, 0.0, 0.0)
    assert bridge.mount_for(Camera(mount="belly")).offset_body_m == MOUNT_OFFSETS_M["belly"]
    assert bridge.mount_for(Camera(mount="belly", offset_m=(0.2, 0.1, 0.5))).offset_body_m == (0.2, 0.1, 0.5)
    assert bridge.mount_for(Camera(mount="nose", pitch_deg=-3.0)).pitch_deg == -3.0


def test_pose_for_is_the_hall_camera_pose_and_aim_centres_the_target(egfd):
    cam = Camera(mount="belly", pitch_deg=-5.0)
    s = bridge.state_at(egfd, -2500.0, 20.0, 250.0, pitch_deg=-3.0, roll_deg=4.0)
    pose = bridge.pose_for(egfd, s, cam)
    pos, rot = camera_pose_enu(egfd, s, Mount("belly", -5.0, MOUNT_OFFSETS_M["belly"]))
    np.testing.assert_allclose(pose.position, pos)
    np.testing.assert_allclose(pose.R, rot)
    target = egfd.runway_to_enu(np.array([300.0, 0.0, 0.0]))
    aimed = bridge.aim_state(egfd, s, cam, target)
    intr = bridge.intrinsics_for(cam)
    uv, _ = project_points(target[None], bridge.pose_for(egfd, aimed, cam), intr)
    assert uv[0] == pytest.approx([intr.cx, intr.cy], abs=1e-3)
    assert aimed.roll_rad == s.roll_rad
    assert isinstance(pose, CameraPose)


def test_motion_blur_follows_the_body_rates(egfd):
    from dataclasses import replace

    cam = Camera(mount="belly", pitch_deg=0.0, fps=25.0, motion_blur=True)
    s = replace(bridge.state_at(egfd, -1000.0, 0.0, 100.0), pitch_rate_rad_s=0.2)
    model = bridge.camera_model_for(cam, s)
    fy = bridge.intrinsics_for(cam).fy
    # a pitch-up rate moves the scene down the image: along v, fy * q over half a frame
    assert model.motion_blur_px == pytest.approx(fy * 0.2 * 0.5 / 25.0)
    assert abs(model.motion_blur_angle_deg) == pytest.approx(90.0)
    assert bridge.camera_model_for(Camera(), s).motion_blur_px == 0.0  # motion_blur off


def test_scene_approach_lights_reach_the_landing_runway(egfd):
    from pydantic import ValidationError

    from scenes.lights import approach_type
    from sitl.config.scenario import Scene

    assert approach_type(bridge.airport_for(egfd, 0).runway) == "cat1"  # 2286 x 46 m, lighted: by the rule
    airport = bridge.airport_for(egfd, 0, scene=Scene(approach_lights="simple", water="off"))
    assert airport.runway.approach_lights == "simple" and approach_type(airport.runway) == "simple"
    assert all(r.approach_lights == "auto" for r in airport.other_runways)
    with pytest.raises(ValidationError, match="approach_lights"):
        Scene(approach_lights="cat3")
    assert bridge.airport_for(egfd, 0).shoulders is None
    assert bridge.airport_for(egfd, 0, scene=Scene(shoulders="on", water="off")).shoulders is True
    assert bridge.airport_for(egfd, 0, scene=Scene(shoulders="off", water="off")).shoulders is False
