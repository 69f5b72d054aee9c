"""How each runway surface looks: albedo, paint wear, and whether it is paved.

The pavement shader (``shaders.PAVEMENT_FS``) reads the runway texture's channels by this table:
on paved runways G is tyre rubber and B slab joints, repair patches and cracks, both darkening
the pavement; on unpaved runways (grass, gravel, dirt) there is no paint, G is the wheel tracks
(mixed towards ``track_albedo``) and B the white edge markers. Albedos are linear-light.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.types import SURFACES, Surface

ASPHALT_ALBEDO = (0.085, 0.085, 0.09)  # the same values as scenes.airport's (today's pictures)
CONCRETE_ALBEDO = (0.30, 0.29, 0.27)
GRASS_ALBEDO = (0.20, 0.31, 0.09)  # mown turf, a little yellower than the airfield's grass
GRAVEL_ALBEDO = (0.27, 0.25, 0.22)
DIRT_ALBEDO = (0.21, 0.15, 0.09)
MARKER_ALBEDO = 0.70  # white-painted edge boards, weathered


@dataclass(frozen=True)
class SurfaceLook:
    albedo: tuple[float, float, float]
    paint_wear: float  # 0..1: how much of the paint the shader wears away
    paved: bool
    track_albedo: tuple[float, float, float] = (0.0, 0.0, 0.0)  # unpaved: the wheel tracks' colour
    worn: bool = False  # rubber, patches and cracks beyond everyday wear, seeded per airport


LOOKS: dict[str, SurfaceLook] = {
    "asphalt": SurfaceLook(ASPHALT_ALBEDO, 0.15, True),
    "concrete": SurfaceLook(CONCRETE_ALBEDO, 0.1, True),
    "asphalt-worn": SurfaceLook(ASPHALT_ALBEDO, 0.75, True, worn=True),
    "concrete-patched": SurfaceLook(CONCRETE_ALBEDO, 0.5, True, worn=True),
    "grass-edge": SurfaceLook(ASPHALT_ALBEDO, 0.4, True),
    "grass": SurfaceLook(GRASS_ALBEDO, 0.0, False, track_albedo=(0.22, 0.22, 0.11)),  # flattened, yellowed grass
    "gravel": SurfaceLook(GRAVEL_ALBEDO, 0.0, False, track_albedo=(0.19, 0.175, 0.15)),  # packed, darker ruts
    "dirt": SurfaceLook(DIRT_ALBEDO, 0.0, False, track_albedo=(0.27, 0.20, 0.13)),  # dry, lighter ruts
}
assert set(LOOKS) == set(SURFACES), "every scenes surface needs a look"


def surface_look(surface: Surface) -> SurfaceLook:
    if surface not in LOOKS:
        raise ValueError(f"surface must be one of {SURFACES}, got {surface!r}")
    return LOOKS[surface]


def paint_wear(surface: Surface, seed: int) -> float:
    """The paint wear the shader applies: the table's value, and for the worn surfaces one drawn
    from the airport's seed (0.55..0.9), so two worn airports do not fade alike."""
    look = surface_look(surface)
    if not look.worn:
        return look.paint_wear
    return float(np.random.default_rng([int(seed) & 0xFFFFFFFF, 17]).uniform(0.55, 0.9))
