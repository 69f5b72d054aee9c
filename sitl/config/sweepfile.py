"""Sweep files: a base scenario, axes (grid or random) and named cases, expanded into runs.

Every run of a sweep is validated here, before the first one starts, so a typo in an axis name
or a value out of range fails at once, naming the axis.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from sitl.config import paths
from sitl.config.scenario import load_scenario
from sitl.config.yamlio import load_yaml
from sitl.errors import InputError

SWEEP_DIR = paths.sweeps_dir()


class Range(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    min: float
    max: float
    integer: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if self.max < self.min:
            raise ValueError(f"max ({self.max}) is below min ({self.min})")
        return self


class Case(BaseModel):
    """A named bundle of overrides: one value of the sweep's ``cases`` dimension. ``group`` is the
    class the case is reported under (several cases may share one, e.g. dusk and night under
    "adverse lighting"); it defaults to the name."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    group: str | None = None
    set: dict[str, Any] = Field(default_factory=dict, description="overrides of this case")


class SweepFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = "sweep"
    description: str = ""
    base: str = Field(description="the base scenario, relative to the sweep file or a shipped name")
    mode: Literal["grid", "random"] = "grid"
    samples: int = Field(default=0, ge=0, le=100000, description="runs to draw in random mode")
    seed: int = Field(default=0, ge=0)
    axes: dict[str, list[Any] | Range] = Field(default_factory=dict)
    fixed: dict[str, Any] = Field(default_factory=dict, description="overrides applied to every run")
    cases: list[Case] = Field(default_factory=list, description="named override bundles, crossed with the axes")

    @model_validator(mode="after")
    def _consistent(self) -> SweepFile:
        if self.mode == "grid":
            bad = [k for k, v in self.axes.items() if isinstance(v, Range)]
            if bad:
                raise ValueError(f"grid axes need lists of values, not ranges: {', '.join(bad)}")
        elif self.samples < 1:
            raise ValueError("random mode needs samples >= 1")
        names = [c.name for c in self.cases]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"case names must be unique: {', '.join(dup)}")
        return self


@dataclass(frozen=True)
class RunSpec:
    index: int
    run_id: str
    overrides: dict[str, Any]
    case: str | None = None
    case_group: str | None = None


@dataclass(frozen=True)
class Sweep:
    name: str
    source: Path
    base: Path
    runs: tuple[RunSpec, ...]
    axes: tuple[str, ...]

    @property
    def has_cases(self) -> bool:
        return any(r.case for r in self.runs)


def _run_id(index: int, overrides: dict[str, Any], case: str | None = None) -> str:
    key = overrides if case is None else {"case": case, **overrides}
    digest = hashlib.sha1(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:8]
    return f"{index:05d}-{digest}"


def load_sweep(path: str | Path) -> Sweep:
    """Parse, expand and validate a sweep file: every run's scenario is validated here."""
    path = Path(path)
    if not path.is_file():
        path = paths.shipped(path, SWEEP_DIR, ".yaml") or path
    raw = load_yaml(path)
    try:
        spec = SweepFile.model_validate(raw or {})
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise InputError(str(path), loc, err["msg"].replace("Value error, ", "")) from None
    base = _resolve_base(spec.base, path)
    runs = _expand(spec)
    # Validate before anything runs. An axis that is not a scenario field is named as the axis.
    for axis in spec.axes:
        try:
            load_scenario(base, {**spec.fixed, axis: _first_value(spec.axes[axis])})
        except InputError as exc:
            if exc.field.startswith(axis) or "unknown key" in exc.message:
                why = f"not a valid scenario field or value: {exc.message}"
                raise InputError(str(path), f"axes.{axis}", why) from None
            raise
    for i, case in enumerate(spec.cases):
        try:
            load_scenario(base, {**spec.fixed, **case.set})
        except InputError as exc:
            raise InputError(str(path), f"cases[{i}] ({case.name}).set.{exc.field}", exc.message) from None
    for run in runs:
        try:
            load_scenario(base, run.overrides)
        except InputError as exc:
            raise InputError(str(path), f"run {run.index} ({exc.field})", exc.message) from None
    return Sweep(spec.name, path, base, tuple(runs), tuple(spec.axes))


def _first_value(axis: list[Any] | Range) -> Any:
    return axis.min if isinstance(axis, Range) else (axis[0] if axis else None)


def _resolve_base(base: str, sweep_path: Path) -> Path:
    """Beside the sweep file, else a shipped scenario of that name."""
    local = paths.resolve_relative(base, sweep_path)
    if local.is_file():
        return local
    shipped = paths.shipped(Path(base).name, paths.scenarios_dir(), ".yaml")
    if shipped is not None:
        return shipped
    raise InputError(str(sweep_path), "base", f"no such scenario: {base}")


def _expand(spec: SweepFile) -> list[RunSpec]:
    names = list(spec.axes)
    if spec.mode == "grid":
        combos = itertools.product(*(spec.axes[n] for n in names)) if names else [()]
        rows = [dict(zip(names, combo, strict=True)) for combo in combos]
    else:
        rng = np.random.default_rng(spec.seed)
        rows = []
        for _ in range(spec.samples):
            row = {}
            for n in names:
                axis = spec.axes[n]
                if isinstance(axis, Range):
                    v = float(rng.uniform(axis.min, axis.max))
                    row[n] = int(round(v)) if axis.integer else round(v, 6)
                else:
                    row[n] = axis[int(rng.integers(len(axis)))]
            rows.append(row)
    out = []
    cases = spec.cases or [None]
    for case in cases:
        for row in rows:
            i = len(out)
            overrides = {**spec.fixed, **(case.set if case else {}), **row}
            name = case.name if case else None
            group = (case.group or case.name) if case else None
            out.append(RunSpec(i, _run_id(i, overrides, name), overrides, name, group))
    return out
