"""Shared fixtures. Tests use the real components: JSBSim, the runway data, pymavlink."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.world import runway_data as data

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def data_dir() -> Path:
    # No skip when the data is missing: that is a broken checkout, and CI must go red.
    return data.data_dir()


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT
