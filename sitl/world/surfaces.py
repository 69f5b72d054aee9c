"""OurAirports' runway ``surface`` codes → the surface kinds the hall knows.

The column is free text written by many national sources (48,184 runways, about 1,600 distinct
spellings). Most rows follow the FAA's style: a material code, optionally a condition after a dash
(``ASPH-G`` good, ``TURF-F`` fair, ``GRVL-P`` poor, ``-E`` excellent), and mixed surfaces listed
main material first (``ASPH-TURF``, ``TURF/DIRT``, ``ASPH/ CONC``). The kind is read from the
first material token; a poor (``-P``) condition marks the pavement worn.

==========  ==========================================================================
kind        codes (the first token, upper-cased)
==========  ==========================================================================
asphalt     ASP ASPH ASPHALT BIT BITUMEN BITUMINOUS TAR TARMAC MAC MACADAM PAVED
            PAV SEALED BLACKTOP
concrete    CON CONC CONCRETE PEM (FAA: partly concrete, asphalt or bitumen macadam)
grass       GRS GRASS GRASSED TURF SOD GRAS GRE (taken as grass: the South American
            lists that use it write it on unlit field strips)
gravel      GVL GRVL GRV GRAVEL GRAV PIÇARRA PICARRA CRUSHED COR CORAL SHALE LAT
            LATERITE ROCK SCORIA CINDERS
dirt        DIRT EARTH TER TERRA SAND SAN CLAY SOIL GROUND LOAM SILT DRT
water       WATER WAT (seaplane lanes: refused as a landing runway, never drawn)
==========  ==========================================================================

Anything else (empty, ``UNK``, single letters whose meaning differs between the lists that use
them, mats, metal, wood, roof tops) is drawn as asphalt, as every runway was before: a paved
runway is the conservative picture for the vision pipeline.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

SurfaceKind = Literal["asphalt", "concrete", "grass", "gravel", "dirt", "water"]
SURFACE_KINDS: tuple[str, ...] = ("asphalt", "concrete", "grass", "gravel", "dirt", "water")

SURFACE_CODES: dict[str, SurfaceKind] = {
    **dict.fromkeys(("ASP", "ASPH", "ASPHALT", "BIT", "BITUMEN", "BITUMINOUS", "TAR", "TARMAC", "MAC", "MACADAM",
                     "PAVED", "PAV", "SEALED", "BLACKTOP"), "asphalt"),
    **dict.fromkeys(("CON", "CONC", "CONCRETE", "PEM"), "concrete"),
    **dict.fromkeys(("GRS", "GRASS", "GRASSED", "TURF", "SOD", "GRAS", "GRE"), "grass"),
    **dict.fromkeys(("GVL", "GRVL", "GRV", "GRAVEL", "GRAV", "PIÇARRA", "PICARRA", "CRUSHED", "COR", "CORAL",
                     "SHALE", "LAT", "LATERITE", "ROCK", "SCORIA", "CINDERS"), "gravel"),
    **dict.fromkeys(("DIRT", "EARTH", "TER", "TERRA", "SAND", "SAN", "CLAY", "SOIL", "GROUND", "LOAM", "SILT",
                     "DRT"), "dirt"),
    **dict.fromkeys(("WATER", "WAT"), "water"),
}
CONDITIONS = {"E": "excellent", "G": "good", "F": "fair", "P": "poor"}
_TOKENS = re.compile(r"[\s/,;\-()+&]+")


@dataclass(frozen=True)
class SurfaceInfo:
    kind: SurfaceKind
    condition: str | None  # excellent, good, fair, poor; None when the code gives none
    known: bool  # False: the code was not in the table (drawn as asphalt)

    @property
    def worn(self) -> bool:
        return self.condition == "poor"


def surface_info(code: str) -> SurfaceInfo:
    """The kind and condition of an OurAirports ``surface`` code (see the module's table)."""
    tokens = [t for t in _TOKENS.split(code.strip().upper()) if t]
    condition = CONDITIONS.get(tokens[-1]) if len(tokens) > 1 else None
    for t in tokens:
        kind = SURFACE_CODES.get(t)
        if kind is not None:
            return SurfaceInfo(kind, condition, True)
    return SurfaceInfo("asphalt", condition, False)


def surface_kind(code: str) -> SurfaceKind:
    return surface_info(code).kind
