"""Runway surfaces (grass, gravel, dirt, worn asphalt) and the Annex 14 marks by runway class."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from scene_runways import EGFD_17, EGHF_05

from scenes.geometry import approach_pose, project_points
from scenes.markings import aiming_point_layout, end_markings, runway_markings
from scenes.runway_class import class_marks, infer_runway_class, runway_class_of
from scenes.surfaces import LOOKS, paint_wear
from scenes.textures import runway_texture
from scenes.types import SURFACES, Airport, CameraIntrinsics, RunwayGeometry, SurfaceId, Weather

INTR = CameraIntrinsics.from_fov(640, 360, 60.0)
SHORT = RunwayGeometry("09", "27", 30.0, 1000.0, heading_deg=90.0, lighted=False)  # unlit, LDA < 1200 m


def _paint_in(rwy: RunwayGeometry, ids: np.ndarray, pose, rects: list[tuple[float, float, float, float]]) -> int:
    """MARKING pixels of ``ids`` inside the runway-frame rectangles (along0, along1, right0, right1)."""
    mask = np.zeros(ids.shape, np.uint8)
    for s0, s1, t0, t1 in rects:
        corners = rwy.to_enu(np.array([s0, s1, s1, s0]), np.array([t0, t0, t1, t1]))
        uv, z = project_points(corners, pose, INTR)
        assert np.all(z > 0)
        cv2.fillPoly(mask, [np.round(uv).astype(np.int32)], 1)
    return int(np.sum((ids == SurfaceId.MARKING) & (mask > 0)))


def _aiming_rects(rwy: RunwayGeometry) -> list[tuple[float, float, float, float]]:
    s, length, w, gap = aiming_point_layout(rwy.landing_distance_available_m)
    gap = min(gap, rwy.width_m / 2)
    return [(s, s + length, gap / 2, gap / 2 + w), (s, s + length, -gap / 2 - w, -gap / 2)]


def _tdz_rects(rwy: RunwayGeometry) -> list[tuple[float, float, float, float]]:
    m = end_markings(rwy.width_m, rwy.landing_distance_available_m, rwy.designator, 0.0)
    assert m.touchdown_zone  # the layout has touchdown-zone pairs to look for
    return [(p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()) for p in m.touchdown_zone]


def test_every_surface_has_a_look_and_worn_fades_vary_by_seed():
    assert set(LOOKS) == set(SURFACES) and {"asphalt-worn", "concrete-patched", "grass-edge"} <= set(SURFACES)
    assert paint_wear("asphalt", 1) == paint_wear("asphalt", 2) == 0.15  # today's value
    worn = {paint_wear("asphalt-worn", s) for s in range(6)}
    assert len(worn) == 6 and all(0.55 <= w <= 0.9 for w in worn)
    with pytest.raises(ValueError, match="surface"):
        RunwayGeometry("09", "27", 30.0, 1000.0, surface="water")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="runway_class"):
        RunwayGeometry("09", "27", 30.0, 1000.0, runway_class="cat-iii")  # type: ignore[arg-type]


@pytest.mark.parametrize("surface", ["grass", "gravel", "dirt"])
def test_unpaved_runways_have_no_paint_and_edge_markers(surface):
    rwy = replace(SHORT, surface=surface)
    assert runway_markings(rwy) == []
    tex = runway_texture(rwy, seed=4).rgba
    assert tex[..., 0].max() == 0  # no paint texel: nothing can be MARKING
    markers = tex[..., 2] > 128
    cols = np.nonzero(markers.any(axis=0))[0]
    assert len(cols) and (cols.max() >= tex.shape[1] - 12 and cols.min() <= 11)  # at both edges only
    assert not markers[:, 16:-16].any()
    rows = np.nonzero(markers.any(axis=1))[0]
    starts = rows[np.r_[True, np.diff(rows) > 1]]
    assert len(starts) == pytest.approx(1000 / 90, abs=1.5)  # one every ~90 m along the strip
    assert tex[..., 1].max() > 100  # worn wheel tracks


POSE_300 = approach_pose(SHORT, 300.0, 3.0, aim_along_m=150.0)


def test_grass_runway_render_has_no_marking_pixels(renderer):
    grass = replace(SHORT, surface="grass")
    ids = renderer.draw(Airport("TST", grass, seed=1, buildings=False, trees=False), POSE_300, INTR, Weather(),
                        ids=True).ids
    assert np.sum(ids == SurfaceId.RUNWAY) > 1000  # the strip is in view
    assert not np.any(ids == SurfaceId.MARKING)  # (the same view of the paved runway: see the next test)


def test_class_rule_from_the_data_fields():
    assert infer_runway_class(EGFD_17) == "precision"  # 2286 m x 46 m, lighted
    assert infer_runway_class(replace(EGFD_17, lighted=False)) == "non-instrument"
    assert infer_runway_class(replace(EGFD_17, surface="grass")) == "non-instrument"
    assert infer_runway_class(EGHF_05) == "non-precision"  # 1029 m x 30 m, lighted
    assert infer_runway_class(replace(EGHF_05, length_m=700.0)) == "non-instrument"
    main = RunwayGeometry("09", "27", 30.0, 1600.0)
    assert infer_runway_class(main) == "non-precision"
    assert infer_runway_class(main, (EGHF_05,)) == "precision"  # the main runway of a two-runway airport
    assert infer_runway_class(EGHF_05, (main,)) == "non-precision"
    assert runway_class_of(replace(EGHF_05, runway_class="precision")) == "precision"  # set: not inferred
    assert class_marks("non-instrument", 1500.0).aiming_point and not class_marks("non-instrument", 1000.0).aiming_point
    with pytest.raises(ValueError, match="runway_class"):
        class_marks("cat-iii", 2000.0)  # type: ignore[arg-type]


def test_markings_by_class_keep_threshold_designation_centreline():
    rwy = EGFD_17
    polys = {c: runway_markings(replace(rwy, runway_class=c)) for c in ("non-instrument", "non-precision", "precision")}
    assert len(polys["precision"]) > len(polys["non-precision"]) == len(polys["non-instrument"])  # LDA 2191 m
    assert len(runway_markings(rwy)) == len(polys["precision"])  # inferred: precision, today's marks
    short = runway_markings(SHORT)  # non-instrument, LDA < 1200 m: no aiming point
    assert len(short) < len(runway_markings(replace(SHORT, runway_class="non-precision")))
    # side stripes run the length of the runway: only the precision set has a polygon that long
    for c, ps in polys.items():
        longest = max(p[:, 0].max() - p[:, 0].min() for p in ps)
        assert (longest > 2000.0) == (c == "precision")


def test_non_instrument_has_no_aiming_point_or_tdz_paint_and_precision_has_them(renderer):
    pose = POSE_300
    counts = {}
    for c in ("non-instrument", "precision"):
        rwy = replace(SHORT, runway_class=c)
        ids = renderer.draw(Airport("TST", rwy, seed=1, buildings=False, trees=False), pose, INTR, Weather(),
                            ids=True).ids
        counts[c] = (_paint_in(rwy, ids, pose, _aiming_rects(rwy)), _paint_in(rwy, ids, pose, _tdz_rects(rwy)),
                     int(np.sum(ids == SurfaceId.MARKING)))
    assert counts["non-instrument"][:2] == (0, 0)
    assert counts["precision"][0] > 15 and counts["precision"][1] > 5
    assert counts["non-instrument"][2] > 50  # threshold, designation and centreline are still painted


def test_worn_asphalt_is_seeded_per_airport_and_deterministic(renderer):
    worn = replace(EGFD_17, surface="asphalt-worn")
    a, b, c = (runway_texture(worn, s).rgba for s in (5, 5, 6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    plain = runway_texture(EGFD_17, 5).rgba
    assert np.array_equal(a[..., 0], plain[..., 0])  # the same paint (faded in the shader only)
    assert (a[..., 2] > 0).mean() > (plain[..., 2] > 0).mean() + 0.01  # patches and cracks
    assert a[..., 1].astype(float).mean() > plain[..., 1].astype(float).mean()  # more rubber
    pose = approach_pose(worn, 300.0, 3.0)
    airport = Airport("TST", worn, seed=5, buildings=False, trees=False)
    f1 = renderer.draw(airport, pose, INTR, Weather())
    f2 = renderer.draw(airport, pose, INTR, Weather())
    assert f1.rgb.tobytes() == f2.rgb.tobytes()
