"""Small parsers for values users type on the command line, with errors naming the option."""

from __future__ import annotations

import math

from sitl.errors import InputError


def parse_floats(text: str, n: int, option: str) -> list[float]:
    """``n`` comma-separated finite numbers, or InputError naming the option."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise InputError(option, text, f"expected {n} comma-separated numbers")
    return values


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720)."""
    parts = str(text).lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise InputError(option, text, "expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if not (8 <= w <= 16384 and 8 <= h <= 16384):
        raise InputError(option, text, "must be between 8x8 and 16384x16384")
    return w, h
