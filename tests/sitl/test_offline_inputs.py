"""Intrinsics files for the vision tools: the lens model is read, and a wrong one is named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from sitl.errors import InputError
from sitl.offline.inputs import load_intrinsics

K = [[170.0, 0.0, 160.0], [0.0, 170.0, 120.0], [0.0, 0.0, 1.0]]


def _file(tmp_path: Path, **doc) -> str:
    p = tmp_path / "cam.yaml"
    p.write_text(yaml.safe_dump({"K": K, "width": 320, "height": 240, **doc}))
    return str(p)


def test_lens_models_are_read(tmp_path: Path) -> None:
    fish = load_intrinsics(_file(tmp_path, model="fisheye", D=[0.05, 0.01, 0.0, 0.0]), 320, 240)
    assert fish.model == "fisheye" and np.allclose(fish.dist, [0.05, 0.01, 0.0, 0.0])
    brown = load_intrinsics(_file(tmp_path, dist=[-0.12, 0.03, 0.0, 0.0, 0.0]), 320, 240)
    assert brown.model in (None, "brown") and brown.dist[0] == pytest.approx(-0.12)
    pin = load_intrinsics(_file(tmp_path, model="pinhole"), 320, 240)
    assert not np.any(pin.dist)


@pytest.mark.parametrize(("doc", "field"), [({"model": "fishy"}, "model"),
                                            ({"model": "fisheye", "D": [0.1, 0.2]}, "K/dist"),
                                            ({"width": 640}, "width/height")])
def test_bad_intrinsics_are_named(tmp_path: Path, doc: dict, field: str) -> None:
    with pytest.raises(InputError) as exc:
        load_intrinsics(_file(tmp_path, **doc), 320, 240)
    assert exc.value.field == field
