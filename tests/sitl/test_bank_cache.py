"""Reference banks in the user's cache: keyed by everything that shapes them, and built once when
several sweep workers need the same bank at the same moment (one builds under a lock, the others
load what it saved; a half-built bank is never read)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from sitl.bridges import references as refs
from sitl.config import paths

SMALL = {"camera.width_px": 320, "camera.height_px": 180}

BUILD = """
import json, sys
from sitl.bridges.references import build_reference_bank
from sitl.world.setup import prepare
prep = prepare("flight-only", {"camera.width_px": 320, "camera.height_px": 180})
bank = build_reference_bank(prep, count=3, detector="orb", cache_dir=sys.argv[1])
print(json.dumps({"build_id": bank.meta["build_id"], "n": len(bank)}))
"""


def test_eight_workers_build_the_same_bank_once(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    env = {**os.environ, "LP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", BUILD, str(cache)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for _ in range(8)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
        outs.append(json.loads(out.strip().splitlines()[-1]))
    assert {o["n"] for o in outs} == {3}
    assert len({o["build_id"] for o in outs}) == 1  # one build; the other seven loaded it
    banks = [p for p in cache.iterdir() if not p.name.startswith(".")]
    assert len(banks) == 1 and (banks[0] / "manifest.json").is_file()


def test_the_default_cache_is_the_users_not_the_checkout(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(paths.CACHE_ENV, str(tmp_path / "c"))
    assert refs.default_cache_dir() == tmp_path / "c" / "references"
    monkeypatch.delenv(paths.CACHE_ENV)
    root = Path(__file__).resolve().parents[2]
    assert not refs.default_cache_dir().is_relative_to(root)


def test_the_key_follows_the_code_that_draws_the_bank(monkeypatch) -> None:
    from sitl.world.setup import prepare

    prep = prepare("flight-only", SMALL)
    a = refs.bank_cache_key(prep.world, prep.scenario, 3, "orb")
    monkeypatch.setattr(refs, "code_version", lambda: "another-renderer")
    assert refs.bank_cache_key(prep.world, prep.scenario, 3, "orb") != a
    other = prepare("flight-only", {**SMALL, "camera.hfov_deg": 50.0})
    monkeypatch.undo()
    assert refs.bank_cache_key(other.world, other.scenario, 3, "orb") != a


def test_contrast_and_conditions_are_in_the_key_and_the_bank(tmp_path: Path) -> None:
    from sitl.world.setup import prepare

    base = prepare("flight-only", SMALL)
    key = refs.bank_cache_key(base.world, base.scenario, 3, "orb")
    keys = {key}
    for extra in ({"vision.contrast": "clahe"}, {"vision.bank_conditions": ["clear", "fog"]},
                  {"vision.bank_conditions": ["scenario"], "weather.visibility_m": 900}):
        p = prepare("flight-only", {**SMALL, **extra})
        keys.add(refs.bank_cache_key(p.world, p.scenario, 3, "orb"))
    assert len(keys) == 4
    prep = prepare("flight-only", {**SMALL, "vision.contrast": "clahe", "vision.bank_conditions": ["clear", "fog"]})
    bank = refs.build_reference_bank(prep, count=3, detector="orb", cache_dir=tmp_path, near_m=400, far_m=1500)
    # fog (1.2 km) drops the 1500 m view: 3 clear + 2 fog references
    assert bank.meta["conditions"] == ["clear"] * 3 + ["fog"] * 2
    assert [r.name.rsplit("_", 1)[1] for r in bank.references] == ["clear"] * 3 + ["fog"] * 2
    assert bank.contrast == "clahe"
    again = refs.build_reference_bank(prep, count=3, detector="orb", cache_dir=tmp_path, near_m=400, far_m=1500)
    assert again.meta["build_id"] == bank.meta["build_id"]  # loaded from the cache, not rebuilt


def test_a_condition_listed_twice_is_refused() -> None:
    import pytest

    from sitl.errors import InputError
    from sitl.world.setup import prepare

    with pytest.raises(InputError, match="bank_conditions lists a condition twice"):
        prepare("flight-only", {"vision.bank_conditions": ["fog", "fog"]})


def test_the_lights_option_reaches_the_pipelines_roi_stage() -> None:
    from sitl.bridges.vision_seat import pipeline_config
    from sitl.world.setup import prepare

    assert pipeline_config(prepare("flight-only", SMALL)).roi.lights is False
    assert pipeline_config(prepare("flight-only", {**SMALL, "vision.lights": True})).roi.lights is True


def test_the_edge_upscale_option_reaches_the_pipelines_edge_stage() -> None:
    import pytest

    from sitl.bridges.vision_seat import pipeline_config
    from sitl.errors import InputError
    from sitl.world.setup import prepare

    assert pipeline_config(prepare("flight-only", SMALL)).edges.max_upscale == 2.0
    cfg = pipeline_config(prepare("flight-only", {**SMALL, "vision.edge_max_upscale": 1.5}))
    assert cfg.edges.max_upscale == 1.5
    with pytest.raises(InputError, match="edge_max_upscale"):
        prepare("flight-only", {**SMALL, "vision.edge_max_upscale": 0.5})
    assert pipeline_config(prepare("flight-only", SMALL)).edges.sf_blur_sigma == 0.0
    assert pipeline_config(prepare("flight-only", {**SMALL, "vision.sf_blur_sigma": 1.6})).edges.sf_blur_sigma == 1.6
    with pytest.raises(InputError, match="sf_blur_sigma"):
        prepare("flight-only", {**SMALL, "vision.sf_blur_sigma": 9})
    # the forest's noise-adaptive blur: on by default (gate 2 grey levels), 0 turns it off
    assert pipeline_config(prepare("flight-only", SMALL)).edges.sf_noise_gate == 2.0
    assert pipeline_config(prepare("flight-only", {**SMALL, "vision.sf_noise_gate": 0})).edges.sf_noise_gate == 0.0
    with pytest.raises(InputError, match="sf_noise_gate"):
        prepare("flight-only", {**SMALL, "vision.sf_noise_gate": -1})


def test_the_scenarios_own_forest_is_the_one_the_pipeline_loads(tmp_path: Path) -> None:
    import shutil

    import pytest

    from sitl.bridges.vision_seat import pipeline_config
    from sitl.errors import InputError
    from sitl.world.setup import prepare
    from vision.edges import DEFAULT_SF_MODEL

    sf = {**SMALL, "vision.edges": "sf"}
    assert pipeline_config(prepare("flight-only", sf)).edges.model_path == str(DEFAULT_SF_MODEL)
    scenario = tmp_path / "mine.yaml"
    scenario.write_text((paths.scenarios_dir() / "flight-only.yaml").read_text())
    (tmp_path / "models").mkdir()
    shutil.copy(DEFAULT_SF_MODEL, tmp_path / "models" / "forest.yml.gz")
    cfg = pipeline_config(prepare(scenario, {**sf, "vision.sf_model": "models/forest.yml.gz"}))  # beside the file
    assert cfg.edges.model_path == str(tmp_path / "models" / "forest.yml.gz")
    with pytest.raises(InputError, match=r"vision\.sf_model.*no such model file: models/none\.yml\.gz"):
        prepare(scenario, {**sf, "vision.sf_model": "models/none.yml.gz"})
    (tmp_path / "models" / "junk.yml.gz").write_text("not a forest")
    with pytest.raises(InputError, match=r"junk\.yml\.gz.*vision\.sf_model.*not a usable Structured Forests model"):
        prepare(scenario, {**sf, "vision.sf_model": "models/junk.yml.gz"})


def test_a_nose_cameras_bank_masks_the_nose_and_a_belly_cameras_none(tmp_path: Path) -> None:
    import numpy as np

    from scenes.camera import nose_coverage
    from sitl.bridges import scenes as bridge
    from sitl.world.setup import prepare

    nose = prepare("flight-only", {**SMALL, "camera.mount": "nose"})
    bank = refs.build_reference_bank(nose, count=2, detector="orb", cache_dir=tmp_path, near_m=400, far_m=1500)
    covered = nose_coverage(bridge.intrinsics_for(nose.scenario.camera), nose.scenario.camera.nose_top_deg) > 0
    assert covered.any() and bank.mask is not None
    np.testing.assert_array_equal(bank.mask == 0, covered)
    loaded = refs.build_reference_bank(nose, count=2, detector="orb", cache_dir=tmp_path, near_m=400, far_m=1500)
    np.testing.assert_array_equal(loaded.mask, bank.mask)  # saved with the bank, read back from the cache
    belly = prepare("flight-only", {**SMALL, "camera.mount": "belly"})
    assert bridge.view_mask_for(belly.scenario.camera) is None
