"""Property-based fuzzing of what users hand the hall: scenario documents (any keys of the
schema's, any values) and QGC WPL 110 mission files (any numbers). Whatever comes in, the result is
a valid object or an InputError / MissionError with one short line: never another exception, and
never a non-finite number in what was accepted. A bounded, seeded run here; ``make test-slow``
runs a long one."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot_stub import mission as ms
from sitl.config.scenario import Scenario, parse_scenario
from sitl.config.yamlio import parse_yaml
from sitl.errors import InputError


def _field_names(model: type, prefix: str = "") -> list[str]:
    out = []
    for name, f in model.model_fields.items():
        out.append(prefix + name)
        for arg in (getattr(f.annotation, "__args__", None) or (f.annotation,)):
            if isinstance(arg, type) and hasattr(arg, "model_fields"):
                out += _field_names(arg, prefix + name + ".")
    return out


FIELDS = _field_names(Scenario)
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2**40), 2**40))
SCALARS = st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=12), st.sampled_from(["EGFD", "17", "05"]))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=6)


def _nest(flat: dict[str, object]) -> dict:
    doc: dict = {}
    for dotted, v in flat.items():
        node = doc
        parts = dotted.split(".")
        for part in parts[:-1]:
            nxt = node.get(part)
            if not isinstance(nxt, dict):
                nxt = node[part] = {}
            node = nxt
        node[parts[-1]] = v
    return doc


def _all_finite(obj: object) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_all_finite(v) for v in obj.values())
    if isinstance(obj, list | tuple):
        return all(_all_finite(v) for v in obj)
    return True


def check_scenario(flat: dict[str, object]) -> None:
    doc = _nest({"airport": "EGFD", "runway": "17", **flat})
    try:
        sc = parse_scenario(doc, "fuzz.yaml")
    except InputError as exc:
        assert len(exc.one_line()) <= 400 and "\n" not in exc.one_line()
        return
    assert _all_finite(sc.model_dump(mode="python"))


SCENARIO_DOCS = st.dictionaries(st.sampled_from(FIELDS), VALUES, max_size=6)


@settings(max_examples=300, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SCENARIO_DOCS)
def test_scenario_schema_fuzz(flat: dict[str, object]) -> None:
    check_scenario(flat)


@pytest.mark.slow
@settings(max_examples=20_000, derandomize=False, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SCENARIO_DOCS)
def test_scenario_schema_fuzz_long(flat: dict[str, object]) -> None:
    check_scenario(flat)


@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.text(max_size=200))
def test_yaml_text_fuzz(text: str) -> None:
    try:
        parse_yaml(text, "--set", "key")
    except InputError as exc:
        assert "\n" not in exc.one_line() and len(exc.one_line()) <= 400


FIELD = st.one_of(NUMBERS.map(repr), st.sampled_from(["nan", "inf", "-inf", "1e309", "", "x", "16", "3", "0"]))
ROW = st.tuples(*[FIELD] * 12)


def check_mission(rows: list[tuple[str, ...]], tmp: Path) -> None:
    path = tmp / "m.waypoints"
    path.write_text("QGC WPL 110\n" + "".join("\t".join(r) + "\n" for r in rows))
    try:
        m = ms.load_mission(path)
    except ms.MissionError as exc:
        assert "\n" not in exc.message and len(exc.message) <= 2000
        return
    assert not ms.validate_mission(m)
    for it in m.items:
        assert all(math.isfinite(v) for v in (it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg,
                                                it.alt_m))


@settings(max_examples=200, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(ROW, min_size=0, max_size=6))
def test_mission_reader_fuzz(tmp_path: Path, rows: list[tuple[str, ...]]) -> None:
    check_mission(rows, tmp_path)


PLAUSIBLE = st.tuples(st.integers(0, 20).map(str), st.sampled_from(["0", "1"]), st.sampled_from(["0", "3", "10", "6"]),
                      st.sampled_from(["16", "21", "22", "17", "18", "19", "189", "177", "178", "20"]),
                      *[st.floats(-1e6, 1e6).map(repr)] * 4, st.floats(-100, 100).map(repr),
                      st.floats(-200, 200).map(repr), st.floats(-1000, 10000).map(repr), st.just("1"))


@settings(max_examples=200, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(PLAUSIBLE, min_size=1, max_size=8))
def test_mission_reader_fuzz_plausible_items(tmp_path: Path, rows: list[tuple[str, ...]]) -> None:
    check_mission(rows, tmp_path)
