"""The simulator states the onboard room's defaults again where it must not import it (the CLI, for
its start-up time; the scenario schema; the offline option records): each copy must equal the
vision module's own, or a user's ``runway-sitl vision`` and a scenario run would differ silently."""

from __future__ import annotations

import argparse
import dataclasses

from sitl.cli.common import add_sf_flags
from sitl.config.scenario import Vision
from sitl.offline.onboard_process import OnboardOptions
from sitl.offline.vision_replay import VisionReplayOptions
from vision.edges import EdgeConfig
from vision.tracker import TrackerConfig

EDGES = EdgeConfig()


def _defaults(cls: type) -> dict[str, object]:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


def test_the_scenario_schema_has_the_vision_defaults() -> None:
    fields = Vision.model_fields
    assert fields["sf_trees"].default == EDGES.sf_trees
    assert fields["sf_blur_sigma"].default == EDGES.sf_blur_sigma
    assert fields["sf_noise_gate"].default == EDGES.sf_noise_gate
    assert fields["sf_snap_px"].default == EDGES.sf_snap_px
    assert fields["edge_max_upscale"].default == EDGES.max_upscale
    assert fields["redetect_every"].default == TrackerConfig().redetect_every


def test_the_cli_flags_have_the_vision_defaults() -> None:
    p = argparse.ArgumentParser()
    add_sf_flags(p)
    a = p.parse_args([])
    assert (a.sf_trees, a.sf_blur, a.sf_noise_gate, a.sf_snap) == (
        EDGES.sf_trees, EDGES.sf_blur_sigma, EDGES.sf_noise_gate, EDGES.sf_snap_px)


def test_the_offline_options_have_the_vision_defaults() -> None:
    for cls in (VisionReplayOptions, OnboardOptions):
        d = _defaults(cls)
        assert (d["sf_trees"], d["sf_blur"], d["sf_noise_gate"], d["sf_snap"]) == (
            EDGES.sf_trees, EDGES.sf_blur_sigma, EDGES.sf_noise_gate, EDGES.sf_snap_px), cls.__name__
        # None: "the config's own" (onboard passes only what it is given)
        assert d["redetect_every"] in (None, TrackerConfig().redetect_every), cls.__name__
