"""Overrides of scenario fields: dotted keys (``wind.speed_kt``) set on the parsed YAML before
validation, as the CLI's ``--set KEY=VALUE``, sweeps' axes and the Python API give them."""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any

from sitl.config.yamlio import parse_yaml
from sitl.errors import InputError

_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def parse_set(values: Iterable[str]) -> dict[str, Any]:
    """``["wind.crosswind_kt=10", "runway=05"]`` -> ``{"wind.crosswind_kt": 10, "runway": "05"}``.
    Values are YAML; a number with a leading zero stays text (``05`` is a runway designator)."""
    out: dict[str, Any] = {}
    for item in values:
        if "=" not in item:
            raise InputError("--set", item, "expected KEY=VALUE, e.g. --set wind.crosswind_kt=10")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not _KEY.fullmatch(key):
            raise InputError("--set", key, "expected a dotted field name such as approach.glideslope_deg")
        out[key] = raw.strip() if re.fullmatch(r"\s*0\d+\s*", raw) else parse_yaml(raw, "--set", key)
    return out


def apply_overrides(raw: Any, overrides: dict[str, Any], source: str) -> dict:
    """Set dotted keys in a nested dict (copying it)."""
    if not isinstance(raw, dict):
        raise InputError(source, "(top level)", "expected a mapping of keys")
    out = _deep_copy(raw)
    for dotted, value in overrides.items():
        node = out
        parts = dotted.split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise InputError(source, dotted, f"'{part}' is not a mapping")
            node = child
        node[parts[-1]] = value
    return out


def _deep_copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value
