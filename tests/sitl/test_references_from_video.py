"""``references from-video VIDEO --corners CSV --bank DIR`` and the cross-match report (``references check``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sitl.bridges import scenes as bridge
from sitl.bridges.references import _polygon_px, read_corners_csv
from sitl.bridges.renderer import shared_renderer
from sitl.bridges.video import Mp4Writer
from sitl.cli import main
from sitl.errors import InputError
from sitl.world.setup import prepare
from vision.references import ReferenceBank

HEADER = "frame,x1,y1,x2,y2,x3,y3,x4,y4\n"


@pytest.fixture(scope="module")
def flight(data_dir, tmp_path_factory):
    """An earlier flight's video (8 rendered frames down the approach, H.264) and the true corners."""
    prep = prepare("flight-only", {"camera.width_px": 640, "camera.height_px": 360})
    sc, world = prep.scenario, prep.world
    path = tmp_path_factory.mktemp("flight") / "approach.mp4"
    airport, intr = bridge.airport_for(world, sc.seed), bridge.intrinsics_for(sc.camera)
    polys = []
    with Mp4Writer(path, 640, 360, 10.0) as w:
        for k in range(8):
            d = 1100 - 60 * k
            s = bridge.state_at(world, -d, 2.0 - k, (d + 300) * math.tan(math.radians(5)), pitch_deg=-5)
            f = shared_renderer().draw(airport, bridge.pose_for(world, s, sc.camera), intr,
                                       bridge.weather_for(sc.weather, sc.seed), bridge.camera_model_for(sc.camera, s))
            w.write(f.rgb, k / 10.0)
            polys.append(_polygon_px(world, sc, s))
    return path, polys


def _csv(tmp_path, rows: list[str], name: str = "corners.csv"):
    p = tmp_path / name
    p.write_text(HEADER + "".join(r + "\n" for r in rows))
    return p


def _row(frame: int, poly: np.ndarray) -> str:
    return ",".join([str(frame), *(f"{v:.2f}" for v in poly.reshape(-1))])


def test_a_bank_from_marked_frames_with_its_cross_match_report(flight, tmp_path, capsys):
    path, polys = flight
    marked = [0, 2, 4, 7]
    csv = _csv(tmp_path, ["# marked on stills, pixels", *(_row(f, polys[f]) for f in marked)])
    bank_dir = tmp_path / "bank"
    assert main(["references", "from-video", str(path), "--corners", str(csv), "--bank", str(bank_dir)]) == 0
    out = capsys.readouterr().out
    bank = ReferenceBank.load(bank_dir)
    assert [r.name for r in bank.references] == [f"approach_f{f:05d}" for f in marked]
    assert np.allclose(bank.references[2].polygon, polys[4], atol=0.01)
    assert bank.meta["source"] == "video" and bank.meta["videos"] == [str(path)]
    doc = json.loads((bank_dir / "cross_match.json").read_text())
    assert doc["count"] == 4 and len(doc["pairs"]) == 12
    # neighbouring views of one approach find each other, and carry the marked polygon over
    assert doc["found"] >= 3
    good = [r for r in doc["references"] if r["found_by_others"]]
    assert all(r["iou"] > 0.7 and r["inliers"] >= 15 for r in good)
    assert "cross-match:" in out and f"{doc['found']} of 4" in out
    page = (bank_dir / "cross_match.html").read_text()
    assert page.count("<tr>") == 5 and "approach_f00007" in page
    # a wrong corner marking shows in the report: its IoU with what the others carry over drops
    bad = polys[4].copy()
    bad[2:] += (40.0, 0.0)  # far corners dragged to the right
    csv2 = _csv(tmp_path, [_row(5, bad)], "more.csv")
    assert main(["references", "from-video", str(path), "--corners", str(csv2), "--bank", str(bank_dir),
                 "--quiet"]) == 0
    doc = json.loads((bank_dir / "cross_match.json").read_text())
    by = {r["name"]: r for r in doc["references"]}
    assert len(ReferenceBank.load(bank_dir)) == 5
    assert by["approach_f00005"]["iou"] is None or by["approach_f00005"]["iou"] < 0.75
    assert main(["references", "check", "--bank", str(bank_dir), "--quiet"]) == 0


@pytest.mark.parametrize("case", ["header", "number", "order", "beyond", "concave", "empty"])
def test_bad_corner_files_are_one_line_errors_and_write_nothing(case, flight, tmp_path, capsys):
    path, polys = flight
    body = {
        "header": "frame,x1,y1\n0,1,2\n",
        "number": HEADER + "0,1,2,3,4,5,6,7,eight\n",
        "order": HEADER + _row(3, polys[3]) + "\n" + _row(1, polys[1]) + "\n",
        "beyond": HEADER + _row(40, polys[0]) + "\n",
        "concave": HEADER + _row(2, polys[2][[0, 2, 1, 3]]) + "\n",
        "empty": HEADER,
    }[case]
    csv = tmp_path / "c.csv"
    csv.write_text(body)
    out = tmp_path / "bank"
    rc = main(["references", "from-video", str(path), "--corners", str(csv), "--bank", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    expected = {"header": "lacks column(s) x2", "number": "'eight' is not a number", "order": "increasing order",
                "beyond": "no such frame", "concave": "not convex", "empty": "no marked frame"}[case]
    assert expected in err, err
    if case in ("number", "order"):
        assert "c.csv:" in err  # the line is named
    assert not out.exists()


def test_read_corners_csv_keeps_extra_columns_out(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("note,frame,x1,y1,x2,y2,x3,y3,x4,y4\nfirst,3,1,10,9,10,6,2,4,2\n")
    ((frame, poly),) = read_corners_csv(p)
    assert frame == 3 and poly.tolist() == [[1, 10], [9, 10], [6, 2], [4, 2]]
    with pytest.raises(InputError, match="does not exist"):
        read_corners_csv(tmp_path / "none.csv")


def test_a_view_mask_given_to_a_new_bank_is_kept_and_checked(flight, tmp_path, capsys):
    import cv2

    path, polys = flight
    csv = _csv(tmp_path, [_row(f, polys[f]) for f in (0, 3)])
    sc = prepare("flight-only", {"camera.width_px": 640, "camera.height_px": 360}).scenario
    nose = bridge.view_mask_for(sc.camera)
    assert nose is not None  # the fixture's camera sees its nose
    png = tmp_path / "mask.png"
    cv2.imwrite(str(png), nose)
    bank_dir = tmp_path / "bank"
    assert main(["references", "from-video", str(path), "--corners", str(csv), "--bank", str(bank_dir),
                 "--mask", str(png), "--quiet"]) == 0
    bank = ReferenceBank.load(bank_dir)
    np.testing.assert_array_equal(bank.mask, nose)
    u = np.clip(bank.references[0].points[:, 0].round().astype(int), 0, 639)
    v = np.clip(bank.references[0].points[:, 1].round().astype(int), 0, 359)
    assert (nose[v, u] != 0).all()
    # an existing bank keeps its mask; a mask of the wrong size names itself
    assert main(["references", "add", str(path), "--frame", "5", "--roi", ",".join(f"{x:.1f}" for x in
                 polys[5].ravel()), "--bank", str(bank_dir), "--mask", str(png), "--quiet"]) == 2
    assert "--mask" in capsys.readouterr().err
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), nose[::2, ::2])
    assert main(["references", "from-video", str(path), "--corners", str(csv), "--bank", str(tmp_path / "b2"),
                 "--mask", str(small), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "small.png" in err and "320x180" in err and not (tmp_path / "b2" / "manifest.json").exists()
