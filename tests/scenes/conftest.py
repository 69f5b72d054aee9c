"""Shared fixtures: one real EGL renderer for the whole session, and three real runways."""

from __future__ import annotations

import pytest
from scene_runways import EGFD_17

from scenes.renderer import Renderer
from scenes.types import Airport


@pytest.fixture(scope="session")
def renderer() -> Renderer:
    r = Renderer()  # no EGL here is a failure, not a skip: the rig needs it
    yield r
    r.close()


@pytest.fixture(scope="session")
def egfd() -> Airport:
    return Airport("EGFD", EGFD_17, seed=1)
