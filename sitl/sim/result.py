"""A run's result: typed, built once at the end of a run, serialised as ``result.json``.

Nothing edits a result after it is built: the flight, the camera, the vision module and live mode
each hand their part to :func:`sitl.sim.closed_loop.fly`, which builds the one ``RunResult``.
An errored run (bad input found late, an internal error) is an :class:`ErrorResult` instead, so a
folder always says what happened.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

RESULT_FILE = "result.json"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RunwayInfo(_Model):
    airport: str
    designator: str
    heading_deg: float
    length_m: float
    width_m: float
    elevation_m: float
    threshold_lat_deg: float
    threshold_lon_deg: float
    displaced_threshold_m: float
    touchdown_zone_m: float
    source: str
    assumptions: list[str] = Field(default_factory=list)


class Criterion(_Model):
    """One expectation of the scenario, judged on the recorded run."""

    name: str
    passed: bool
    expected: Any
    actual: Any


class CameraInfo(_Model):
    frames: int
    width_px: int
    height_px: int
    fps: float
    gl_renderer: str | None = None  # the OpenGL device that drew the frames (GL_RENDERER)


class SweepInfo(_Model):
    """Where a run sits in a sweep: its id, the overrides of the base scenario, its case."""

    sweep: str
    run_id: str
    overrides: dict[str, Any]
    case: dict[str, str] | None = None
    wall_s: float | None = None
    inputs: str | None = None  # digest of the resolved scenario and the files it names (sitl.evaluation.sweep)


class ErrorInfo(_Model):
    kind: Literal["internal", "input"]
    message: str
    log: str | None = None  # the file in the run folder holding the traceback


class RunResult(_Model):
    """What a run did and how it was judged. ``passed`` is every criterion held."""

    scenario: str
    seed: int
    runway: RunwayInfo
    mission: str
    outcome: str
    reason: str
    sim_time_s: float
    touchdown: dict[str, Any] | None
    touchdowns: int
    glideslope: dict[str, Any]
    go_around: dict[str, Any] | None
    phases: list[dict[str, Any]]
    events: list[dict[str, Any]]
    wind: dict[str, Any]
    mavlink: dict[str, Any]
    criteria: list[Criterion]
    passed: bool
    stopped: str | None = None  # "SIGTERM" etc. when the run was ended from outside
    camera: CameraInfo | None = None
    vision: dict[str, Any] | None = None
    live: dict[str, Any] | None = None
    pacing: dict[str, Any] | None = None
    terrain: dict[str, Any] | None = None  # the ground flown over and the clearance kept (runs with terrain)
    sweep: SweepInfo | None = None

    @model_validator(mode="after")
    def _passed_is_the_criteria(self) -> RunResult:
        if self.passed != all(c.passed for c in self.criteria):
            raise ValueError("passed must equal every criterion held")
        return self

    @property
    def decision(self) -> str | None:
        """The vision module's decision ('land' / 'abort'), None without one."""
        d = (self.vision or {}).get("decision") or {}
        return d.get("action")

    def failed_criteria(self) -> list[Criterion]:
        return [c for c in self.criteria if not c.passed]

    def to_dict(self) -> dict[str, Any]:
        """The ``result.json`` document (optional blocks a run did not have are left out)."""
        doc = self.model_dump(mode="json")
        for key in ("stopped", "camera", "vision", "live", "pacing", "terrain", "sweep"):
            if doc.get(key) is None:
                doc.pop(key, None)
        return doc

    def with_sweep(self, info: SweepInfo) -> RunResult:
        return self.model_copy(update={"sweep": info})


class ErrorResult(_Model):
    """A run that did not produce a result: what went wrong, and where the traceback is."""

    scenario: str | None = None
    seed: int | None = None
    outcome: Literal["error"] = "error"
    error: ErrorInfo
    passed: Literal[False] = False
    criteria: list[Criterion] = Field(default_factory=list)
    sweep: SweepInfo | None = None

    def to_dict(self) -> dict[str, Any]:
        doc = self.model_dump(mode="json")
        if doc.get("sweep") is None:
            doc.pop("sweep", None)
        return doc

    def with_sweep(self, info: SweepInfo) -> ErrorResult:
        return self.model_copy(update={"sweep": info})


AnyResult = RunResult | ErrorResult


def parse_result(doc: dict[str, Any]) -> AnyResult:
    """A ``result.json`` document back as its model."""
    if doc.get("outcome") == "error":
        return ErrorResult.model_validate(doc)
    return RunResult.model_validate(doc)


def load_result(path) -> AnyResult:  # noqa: ANN001 - a path-like
    with open(path, encoding="utf-8") as fh:
        return parse_result(json.load(fh))
