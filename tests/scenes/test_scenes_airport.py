"""Runway furniture, lights and surroundings by airport size (scenes.airport and its parts)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scene_runways import EGFD_17, KSEA_16L

from scenes.airport import build_geometry
from scenes.furniture import has_shoulders, pad_length_m, runway_furniture
from scenes.geometry import approach_pose
from scenes.lights import PAPI, approach_type, runway_lights
from scenes.surroundings import HANGAR_MAX_HEIGHT_M, airport_size
from scenes.types import Airport, CameraIntrinsics, RunwayGeometry, SurfaceId, Weather

GLIDER = RunwayGeometry("09", "27", 10.0, 600.0, heading_deg=90.0, surface="asphalt", lighted=False)
CAT1 = RunwayGeometry("27", "09", 45.0, 2400.0, heading_deg=270.0, approach_lights="cat1")
# a large airport: a second lighted, parallel runway 1.3 km to the right
PARALLEL = RunwayGeometry("16R", "34L", 45.0, 2600.0, heading_deg=180.0, threshold_enu_m=(-1300.0, 200.0, 0.0))
LARGE = Airport("KSEA", KSEA_16L, (PARALLEL,), seed=3)


def _local(rwy: RunwayGeometry, xyz: np.ndarray) -> np.ndarray:
    """(N, 3) ENU -> (N, 2) along, right in ``rwy``'s landing frame."""
    d = np.asarray(xyz)[:, :3] - np.asarray(rwy.threshold_enu_m)
    return np.column_stack([d @ rwy.axis_enu, d @ rwy.right_enu])


def _solid_boxes(solids: np.ndarray) -> list[np.ndarray]:
    return [solids[i:i + 36] for i in range(0, len(solids), 36)]


def test_glider_strip_has_a_hangar_and_windsock_only():
    a = Airport("XGLD", GLIDER, seed=5, trees=False)
    assert airport_size(a) == "strip"
    geo = build_geometry(a)
    ids = {q.surface_id for q in geo.pavements}
    assert SurfaceId.TAXIWAY not in ids and SurfaceId.APRON not in ids  # no taxiway wider than the strip, no apron
    boxes = [b for b in _solid_boxes(geo.solids) if b[0, 9] == SurfaceId.BUILDING]
    assert max(float(b[:, 2].max()) for b in boxes) <= HANGAR_MAX_HEIGHT_M + 1e-4  # no terminal, no tower
    # on the airfield (the villages around are land use, farther than 800 m)
    near = [b for b in boxes if np.abs(_local(GLIDER, b)[:, 1]).max() < 300.0]
    assert 1 <= len(near) <= 3  # a hangar, and the windsock's mast and sock
    assert len(geo.lights) == 0 and approach_type(GLIDER) == "none"


def test_strip_with_trees_and_town_still_has_no_tall_building():
    geo = build_geometry(Airport("EXXX", GLIDER, seed=11))
    tall = [b for b in _solid_boxes(geo.solids) if b[0, 9] == SurfaceId.BUILDING and b[:, 2].max() > 8.0 + 1e-4]
    assert not tall


def test_cat1_approach_lights_reach_900_m_with_crossbar_and_papi():
    rows = runway_lights(CAT1)
    loc = _local(CAT1, rows)
    before = loc[:, 0] < -1.0
    on_axis = before & (np.abs(loc[:, 1]) <= 2.5)
    stations = np.unique(np.round(-loc[on_axis, 0]))
    assert stations.min() == pytest.approx(30.0) and stations.max() == pytest.approx(900.0)
    assert len(stations) == 30  # a barrette every 30 m
    at_300 = before & (np.abs(loc[:, 0] + 300.0) < 0.5)
    assert np.ptp(loc[at_300, 1]) == pytest.approx(30.0)  # the 30 m crossbar at 300 m
    papi = rows[rows[:, 9] == PAPI]
    assert len(papi) == 4
    assert np.all(_local(CAT1, papi)[:, 1] < -CAT1.width_m / 2)  # on the left
    assert sorted(papi[:, 10], reverse=True) == list(papi[:, 10])  # inner unit highest


def test_approach_types_by_rule_and_setting():
    assert approach_type(KSEA_16L) == "cat2"  # 3627 x 46 m, lighted
    assert approach_type(EGFD_17) == "cat1"
    assert approach_type(RunwayGeometry("05", "23", 23.0, 1000.0)) == "simple"
    simple = runway_lights(RunwayGeometry("05", "23", 23.0, 1000.0))
    before = _local(RunwayGeometry("05", "23", 23.0, 1000.0), simple)[:, 0] < -1
    assert _local(RunwayGeometry("05", "23", 23.0, 1000.0), simple)[before, 0].min() == pytest.approx(-420.0)
    unlit_approach = RunwayGeometry("05", "23", 45.0, 2400.0, approach_lights="none")
    assert not np.any(_local(unlit_approach, runway_lights(unlit_approach))[:, 0] < -1.0)


def test_cat2_has_red_side_rows_tdz_and_coded_centreline():
    rows = runway_lights(KSEA_16L)
    loc = _local(KSEA_16L, rows)
    red = (rows[:, 3] > 0.9) & (rows[:, 4] < 0.2)
    inner = (loc[:, 0] < 0) & (loc[:, 0] > -300)
    assert np.any(red & inner & (np.abs(loc[:, 1]) > 5))  # side rows
    lda = KSEA_16L.landing_distance_available_m
    on_cl = (np.abs(loc[:, 1]) < 0.1) & (loc[:, 0] > 0) & (loc[:, 0] < lda)
    last = on_cl & (loc[:, 0] > lda - 300)
    assert np.all(red[last]) and last.sum() >= 15  # red over the last 300 m
    first = on_cl & (loc[:, 0] < lda - 900)
    assert not np.any(red[first])
    tdz = (loc[:, 0] > 30) & (loc[:, 0] < 910) & (np.abs(np.abs(loc[:, 1]) - 9.0) < 5) & ~red
    assert tdz.sum() >= 200


def test_edge_lights_yellow_in_the_caution_zone():
    rows = runway_lights(EGFD_17)
    loc = _local(EGFD_17, rows)
    edge = np.abs(np.abs(loc[:, 1]) - (EGFD_17.width_m / 2 + 1.5)) < 0.01
    lda = EGFD_17.landing_distance_available_m
    yellow = edge & (rows[:, 5] < 0.5) & (rows[:, 4] > 0.5)
    assert np.all(loc[yellow, 0] >= lda - 600 - 1e-6) and yellow.sum() >= 18
    assert np.all(np.diff(np.unique(np.round(loc[edge, 0]))) == 60.0)


def test_large_airport_has_parallel_taxiways_with_connectors():
    assert airport_size(LARGE) == "large"
    geo = build_geometry(LARGE)
    for rwy in (KSEA_16L, PARALLEL):
        taxi = [q for q in geo.pavements if q.surface_id == SurfaceId.TAXIWAY
                and np.allclose(_local(rwy, np.column_stack([q.xy, np.zeros(4)])), q.local, atol=1e-6)]
        lengths = [np.ptp(q.local[:, 0]) for q in taxi]
        parallel = [q for q, n in zip(taxi, lengths, strict=True) if n > 0.9 * rwy.length_m]
        assert len(parallel) == 1
        assert np.all(np.abs(parallel[0].local[:, 1]) > rwy.width_m / 2)  # beside, not on, the runway
        connectors = [q for q, n in zip(taxi, lengths, strict=True) if n < 30]
        assert len(connectors) >= 3  # at both ends and between
    aircraft = [b for b in _solid_boxes(geo.solids) if b[0, 9] == SurfaceId.BUILDING]
    assert len(aircraft) > 10
    assert any(q.surface_id == SurfaceId.APRON for q in geo.pavements)


def test_furniture_rules():
    assert has_shoulders(RunwayGeometry("09", "27", 45.0, 2400.0)) and not has_shoulders(CAT1.__class__(
        "09", "27", 30.0, 2400.0))
    quads = runway_furniture(KSEA_16L, (True, True))
    shoulder = [q for q in quads if q.surface_id == SurfaceId.SHOULDER]
    assert len(shoulder) == 2
    assert max(np.abs(q.local[:, 1]).max() for q in shoulder) == pytest.approx(30.0)  # 60 m overall
    assert pad_length_m(KSEA_16L) == 120.0
    assert any(q.surface_id == SurfaceId.TAXIWAY_PAINT for q in quads)  # chevrons on the stopways
    no_taxi = runway_furniture(KSEA_16L, (False, True))
    turn = [q for q in no_taxi if q.surface_id == SurfaceId.PAD and q.local[:, 0].max() <= 110 - 1e-6 + 1]
    assert turn and all(q.local[:, 1].max() > KSEA_16L.width_m / 2 for q in turn)
    assert any(q.surface_id == SurfaceId.GRASS for q in quads)  # graded end safety areas


def test_geometry_is_deterministic_and_seeded():
    a, b = build_geometry(LARGE), build_geometry(LARGE)
    assert a.solids.tobytes() == b.solids.tobytes() and a.lights.tobytes() == b.lights.tobytes()
    assert [q.xy.tobytes() for q in a.pavements] == [q.xy.tobytes() for q in b.pavements]
    c = build_geometry(Airport("KSEA", KSEA_16L, (PARALLEL,), seed=4))
    assert c.solids.tobytes() != a.solids.tobytes()


def test_lamps_out_keeps_everything_else():
    a = build_geometry(LARGE)
    b = build_geometry(Airport("KSEA", KSEA_16L, (PARALLEL,), seed=3, lamps=False))
    assert len(b.lights) == 0 and a.solids.tobytes() == b.solids.tobytes()


def test_shoulders_at_large_airports_or_on_request():
    def n_shoulders(a: Airport) -> int:
        return sum(q.surface_id == SurfaceId.SHOULDER for q in build_geometry(a).pavements)

    assert n_shoulders(Airport("EGFD", EGFD_17, seed=1)) == 0  # regional: no code D/E traffic assumed
    assert n_shoulders(Airport("EGFD", EGFD_17, seed=1, shoulders=True)) == 2
    assert n_shoulders(LARGE) == 4  # both 45-46 m runways
    assert n_shoulders(replace(LARGE, shoulders=False)) == 0


def test_shoulders_in_the_id_buffer(renderer):
    intr = CameraIntrinsics.from_fov(320, 180, 60.0)
    rwy = RunwayGeometry("17", "35", 45.0, 2600.0, heading_deg=168.0)  # a large airport's runway
    pose = approach_pose(rwy, 600.0, 3.0)
    frame = renderer.draw(Airport("EGXX", rwy, seed=1), pose, intr, Weather(), ids=True)
    n_sh = int((frame.ids == SurfaceId.SHOULDER).sum())
    n_rw = int(np.isin(frame.ids, (SurfaceId.RUNWAY, SurfaceId.MARKING)).sum())
    assert n_sh > 30 and n_rw > 5 * n_sh / 3  # 7.5 m of shoulder on each side of 45 m
    # shoulder pixels lie on both sides of the runway in a row through the middle of the image
    rows = [v for v in range(intr.height) if (frame.ids[v] == SurfaceId.SHOULDER).sum() >= 2]
    v = rows[len(rows) // 2]
    cols_sh = np.flatnonzero(frame.ids[v] == SurfaceId.SHOULDER)
    cols_rw = np.flatnonzero(frame.ids[v] == SurfaceId.RUNWAY)
    assert cols_sh.min() < cols_rw.min() and cols_sh.max() > cols_rw.max()


def test_lamps_write_light_ids_at_night(renderer):
    intr = CameraIntrinsics.from_fov(320, 180, 60.0)
    pose = approach_pose(CAT1, 1500.0, 3.0)
    airport = Airport("EGXX", CAT1, seed=1)
    night = renderer.draw(airport, pose, intr, Weather(night=True), ids=True)
    n = int((night.ids == SurfaceId.LIGHT).sum())
    assert n > 40
    # the glow does not touch the id buffer: without lamps, the same ids but LIGHT
    dark = renderer.draw(Airport("EGXX", CAT1, seed=1, lamps=False), pose, intr, Weather(night=True), ids=True)
    other = night.ids != SurfaceId.LIGHT
    assert np.array_equal(night.ids[other], dark.ids[other])
    assert night.rgb.astype(int).sum() > dark.rgb.astype(int).sum()


def test_regional_airport_has_a_terminal_no_tower_and_turn_pads():
    a = Airport("EGFD", EGFD_17, seed=1, trees=False)
    assert airport_size(a) == "regional"
    geo = build_geometry(a)
    near = [b for b in _solid_boxes(geo.solids) if b[0, 9] == SurfaceId.BUILDING
            and np.abs(_local(EGFD_17, b)[:, 1]).max() < 600.0]
    heights = sorted(float(b[:, 2].max()) for b in near)
    assert heights and heights[-1] <= 9.0 + 1e-4  # a low terminal and hangars, no tower
    ids = [q.surface_id for q in geo.pavements]
    assert SurfaceId.APRON in ids and SurfaceId.TAXIWAY in ids
    pads = [q for q in geo.pavements if q.surface_id == SurfaceId.PAD]
    s0, s1 = -EGFD_17.displaced_threshold_m, EGFD_17.length_m - EGFD_17.displaced_threshold_m
    # turn pads at both ends (no parallel taxiway reaches them), beside the runway
    beside = [q for q in pads if q.local[:, 1].__abs__().max() > 30.0 + 1.0]
    assert any(q.local[:, 0].min() >= s0 - 1e-6 and q.local[:, 0].max() <= s0 + 110 + 1e-6 for q in beside)
    assert any(q.local[:, 0].max() <= s1 + 1e-6 and q.local[:, 0].min() >= s1 - 110 - 1e-6 for q in beside)


def test_unpaved_runways_get_no_paved_furniture():
    from scenes.furniture import is_paved
    from scenes.types import SURFACES, UNPAVED_SURFACES

    for s in SURFACES:
        rwy = RunwayGeometry("09", "27", 46.0, 2000.0, surface=s)
        assert is_paved(rwy) == (s not in UNPAVED_SURFACES), s
        paved = [q for q in runway_furniture(rwy, (False, False)) if q.surface_id != SurfaceId.GRASS]
        assert bool(paved) == is_paved(rwy), s  # unpaved runways keep only graded ground (RESA)
    assert runway_furniture(RunwayGeometry("09", "27", 46.0, 2000.0, surface="grass-edge"), (False, False))


def test_land_use_follows_the_region():
    def trees(icao: str) -> int:
        g = build_geometry(Airport(icao, EGFD_17, seed=2, buildings=False))
        return int((g.solids[:, 9] == SurfaceId.TREE).sum())

    assert trees("CYXX") > trees("LXXX")  # Canada: more forest than southern Europe


def test_large_airport_at_night_renders_the_same_bytes(renderer):
    intr = CameraIntrinsics.from_fov(320, 180, 60.0)
    pose = approach_pose(KSEA_16L, 1500.0, 3.0)
    a = renderer.draw(LARGE, pose, intr, Weather(night=True), ids=True)
    b = renderer.draw(LARGE, pose, intr, Weather(night=True), ids=True)
    assert a.rgb.tobytes() == b.rgb.tobytes() and a.ids.tobytes() == b.ids.tobytes()
    assert (a.ids == SurfaceId.LIGHT).sum() > 20
