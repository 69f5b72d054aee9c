"""Reference bank: build, save/load round trip, digest-based cache, and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from vision_synth import reference_frames

import vision.references as references
from vision.references import BankError, ReferenceBank


def _small_bank_inputs(n: int = 3):
    refs = reference_frames()[:n]
    return [f.image for f in refs], [f.polygon for f in refs]


def test_build_save_load_round_trip(tmp_path) -> None:
    images, polys = _small_bank_inputs()
    bank = ReferenceBank.build(images, polys, detector="surf", meta={"airport": "SYNTH"})
    assert len(bank) == 3 and all(len(r.keypoints) >= 100 for r in bank.references)
    assert bank.references[0].descriptors.shape[1] == 64
    # keypoints are in full-image coordinates although detection ran at work_scale 0.5
    h, w = images[0].shape[:2]
    pts = bank.references[0].points
    assert pts[:, 0].max() > w * 0.6 and pts[:, 1].max() > h * 0.6 and pts.min() >= -1
    bank.save(tmp_path / "bank")
    manifest = json.loads((tmp_path / "bank" / "manifest.json").read_text())
    assert manifest["detector"] == "surf" and len(manifest["entries"]) == 3 and manifest["meta"]["airport"] == "SYNTH"
    back = ReferenceBank.load(tmp_path / "bank", detector="surf", params=bank.detector_params)
    assert len(back) == 3 and back.work_scale == bank.work_scale
    for a, b in zip(bank.references, back.references, strict=True):
        assert a.digest == b.digest and a.name == b.name
        np.testing.assert_array_equal(a.keypoints, b.keypoints)
        np.testing.assert_array_equal(a.descriptors, b.descriptors)
        np.testing.assert_allclose(a.polygon, b.polygon)


def test_cache_reuses_unchanged_entries_and_recomputes_changed(tmp_path, monkeypatch) -> None:
    images, polys = _small_bank_inputs()
    ReferenceBank.build(images, polys, cache_dir=tmp_path)
    calls = []
    real = references.detect_features
    monkeypatch.setattr(references, "detect_features", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = ReferenceBank.build(images, polys, cache_dir=tmp_path)
    assert calls == []  # all three came from the cache
    changed = [im.copy() for im in images]
    changed[1][:20] = 0  # one image edited: only its digest changes
    third = ReferenceBank.build(changed, polys, cache_dir=tmp_path)
    assert len(calls) == 1
    assert third.references[1].digest != again.references[1].digest
    assert third.references[0].digest == again.references[0].digest
    # other detector parameters invalidate everything
    ReferenceBank.build(images, polys, params={"hessian_threshold": 300.0}, cache_dir=tmp_path)
    assert len(calls) == 4


def test_add_appends_a_reference() -> None:
    images, polys = _small_bank_inputs(2)
    bank = ReferenceBank.build(images[:1], polys[:1])
    ref = bank.add(images[1], polys[1], name="extra")
    assert len(bank) == 2 and ref.name == "extra" and bank.references[1] is ref


def test_empty_and_mismatched_inputs_are_clear_errors() -> None:
    images, polys = _small_bank_inputs(2)
    with pytest.raises(BankError, match="no reference images"):
        ReferenceBank.build([], [])
    with pytest.raises(BankError, match="2 images but 1 polygons"):
        ReferenceBank.build(images, polys[:1])
    bowtie = polys[0][[0, 2, 1, 3]]
    with pytest.raises(BankError, match="not convex"):
        ReferenceBank.build(images[:1], [bowtie])
    with pytest.raises(BankError, match=r"\(4, 2\)"):
        ReferenceBank.build(images[:1], [polys[0][:3]])
    with pytest.raises(BankError, match="uint8"):
        ReferenceBank.build([images[0].astype(np.float32)], polys[:1])
    with pytest.raises(BankError, match="unknown detector"):
        ReferenceBank.build(images[:1], polys[:1], detector="akaze")
    with pytest.raises(BankError, match="bad parameters for detector 'sift'"):
        ReferenceBank.build(images[:1], polys[:1], detector="sift", params={"n_features": 5})
    with pytest.raises(BankError, match="keypoints"):
        ReferenceBank.build([np.full((360, 640), 128, np.uint8)], polys[:1])  # textureless


def test_load_errors_name_the_path_and_the_problem(tmp_path) -> None:
    missing = tmp_path / "nope"
    with pytest.raises(BankError, match=f"{missing}.*does not exist"):
        ReferenceBank.load(missing)
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(BankError, match="no manifest.json"):
        ReferenceBank.load(tmp_path / "empty_dir")
    images, polys = _small_bank_inputs(2)
    d = ReferenceBank.build(images, polys).save(tmp_path / "bank")
    with pytest.raises(BankError, match=f"{d}.*built with detector 'surf'.*'orb' was asked"):
        ReferenceBank.load(d, detector="orb")
    with pytest.raises(BankError, match=r"differ in \['hessian_threshold'\]"):
        ReferenceBank.load(d, params={"hessian_threshold": 999.0})
    with pytest.raises(BankError, match="work_scale 0.5, asked for 1.0"):
        ReferenceBank.load(d, work_scale=1.0)
    m = json.loads((d / "manifest.json").read_text())
    # a manifest listing more entries than the features file holds: files do not belong together
    (d / "manifest.json").write_text(json.dumps({**m, "entries": m["entries"] * 2}))
    with pytest.raises(BankError, match="entry 2 .* missing from the features file"):
        ReferenceBank.load(d)
    (d / "manifest.json").write_text(json.dumps({**m, "entries": []}))
    with pytest.raises(BankError, match=f"reference bank {d} is empty"):
        ReferenceBank.load(d)
    (d / "manifest.json").write_text("{not json")
    with pytest.raises(BankError, match="unreadable manifest"):
        ReferenceBank.load(d)
    (d / "manifest.json").write_text(json.dumps(m))
    (d / "features.npz").write_bytes(b"truncated")
    with pytest.raises(BankError, match="features.npz: unreadable features"):
        ReferenceBank.load(d)


def test_view_mask_keeps_keypoints_off_the_airframe_and_round_trips(tmp_path) -> None:
    images, polys = _small_bank_inputs(2)
    h, w = images[0].shape[:2]
    mask = np.full((h, w), 255, np.uint8)
    top, left, right = 252, 192, 448  # even: the half-size mask below is the same nose
    mask[top:, left:right] = 0  # the nose
    plain = ReferenceBank.build(images, polys, work_scale=1.0)
    bank = ReferenceBank.build(images, polys, work_scale=1.0, mask=mask)
    m = references.MASK_MARGIN_PX
    for r0, r in zip(plain.references, bank.references, strict=True):
        u, v = r.points[:, 0], r.points[:, 1]
        near = (v > top - m) & (u > left - m) & (u < right + m)
        assert not near.any()  # none on the airframe or within the margin of it
        u0, v0 = r0.points[:, 0], r0.points[:, 1]
        assert ((v0 > top) & (u0 > left) & (u0 < right)).any()  # the unmasked bank had some there
        assert r.digest != r0.digest
    bank.save(tmp_path / "bank")
    assert json.loads((tmp_path / "bank" / "manifest.json").read_text())["mask"] == "mask.png"
    back = ReferenceBank.load(tmp_path / "bank")
    np.testing.assert_array_equal(back.mask, mask)
    assert [r.digest for r in back.references] == [r.digest for r in bank.references]
    # a mask of another size is resized to the image (nearest pixel)
    half = ReferenceBank.build(images, polys, work_scale=1.0, mask=mask[::2, ::2].copy())
    np.testing.assert_array_equal(half.references[0].keypoints, bank.references[0].keypoints)


def test_bad_view_masks_are_clear_errors(tmp_path) -> None:
    images, polys = _small_bank_inputs(1)
    with pytest.raises(BankError, match="every pixel is 0"):
        ReferenceBank.build(images, polys, mask=np.zeros(images[0].shape[:2], np.uint8))
    with pytest.raises(BankError, match=r"uint8 or bool"):
        ReferenceBank.build(images, polys, mask=np.ones(images[0].shape[:2], np.float32))
    bank = ReferenceBank.build(images, polys, mask=np.full(images[0].shape[:2], 255, np.uint8))
    bank.save(tmp_path / "b")
    (tmp_path / "b" / "mask.png").unlink()
    with pytest.raises(BankError, match=r"mask\.png.*missing"):
        ReferenceBank.load(tmp_path / "b")


def test_the_masked_median_is_numpys() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        g = rng.integers(0, rng.integers(1, 256), (rng.integers(1, 40), rng.integers(1, 40)), dtype=np.uint8)
        seen = rng.random(g.shape) < rng.random()
        if seen.any():
            assert references._median_u8(g, seen) == int(np.uint8(np.median(g[seen])))
