"""Which ICAO Annex 14 runway class a runway is, and which marks that class carries.

Annex 14, Volume I, chapter 5 (5.2) gives each class of paved runway its own set of marks:

================  =========  ===========  ==========  ============  ==============  ============
class             threshold  designation  centreline  aiming point  touchdown zone  side stripes
================  =========  ===========  ==========  ============  ==============  ============
non-instrument    yes        yes          yes         LDA >= 1200   no              no
non-precision     yes        yes          yes         yes           no              no
precision         yes        yes          yes         yes           yes             yes
================  =========  ===========  ==========  ============  ==============  ============

(aiming point: 5.2.5.1 on instrument runways of code 2-4 and non-instrument runways of code 3-4,
code 3 starting at 1200 m; touchdown zone: 5.2.6.1 on precision approach runways; side stripes:
5.2.7.1 between the thresholds of precision approach runways.) Unpaved runways carry no paint.

The runway data (OurAirports) does not say which approaches a runway has, so the class is
inferred from what it does say, ``infer_runway_class``:

1. unpaved (grass, gravel, dirt) or unlit → non-instrument: an instrument approach needs runway
   lights, and an unlit runway is flown by day in sight of the ground;
2. lighted, at least 1800 m long and 45 m wide → precision: the size of a code 4 runway built for an
   ILS (Annex 14 asks 45 m for code 4, and most such lighted runways have one);
3. lighted, at least 1500 m × 30 m and the longest of an airport with several runways → precision:
   the main runway of a multi-runway regional airport;
4. lighted, at least 800 m long → non-precision (code 2 and up: a lit runway with an RNAV or NDB
   approach);
5. anything shorter → non-instrument.

A scenario can set the class of the landing runway (``scene.runway_class``); the hall then puts
it in ``RunwayGeometry.runway_class`` and this rule is not used for that runway.
"""

from __future__ import annotations

from dataclasses import dataclass

from scenes.types import RunwayClass, RunwayGeometry

PRECISION_LENGTH_M, PRECISION_WIDTH_M = 1800.0, 45.0
MAIN_RUNWAY_LENGTH_M, MAIN_RUNWAY_WIDTH_M = 1500.0, 30.0
NON_PRECISION_LENGTH_M = 800.0
AIMING_POINT_NON_INSTRUMENT_LDA_M = 1200.0  # code 3 and up


@dataclass(frozen=True)
class ClassMarks:
    """Which Annex 14 marks a runway end carries (threshold, designation and centreline: always,
    on paved runways)."""

    aiming_point: bool
    touchdown_zone: bool
    side_stripes: bool


def infer_runway_class(rwy: RunwayGeometry, others: tuple[RunwayGeometry, ...] = ()) -> RunwayClass:
    """The class the rule of the module docstring gives ``rwy``; ``others`` are the airport's other
    runways (they decide whether ``rwy`` is the main runway of a multi-runway airport)."""
    if not rwy.paved or not rwy.lighted:
        return "non-instrument"
    if rwy.length_m >= PRECISION_LENGTH_M and rwy.width_m >= PRECISION_WIDTH_M - 0.5:
        return "precision"
    longest = all(rwy.length_m >= o.length_m for o in others)
    if others and longest and rwy.length_m >= MAIN_RUNWAY_LENGTH_M and rwy.width_m >= MAIN_RUNWAY_WIDTH_M - 0.5:
        return "precision"
    if rwy.length_m >= NON_PRECISION_LENGTH_M:
        return "non-precision"
    return "non-instrument"


def runway_class_of(rwy: RunwayGeometry, others: tuple[RunwayGeometry, ...] = ()) -> RunwayClass:
    """The class set on ``rwy``, or the inferred one when it is None."""
    return rwy.runway_class if rwy.runway_class is not None else infer_runway_class(rwy, others)


def class_marks(runway_class: RunwayClass, lda_m: float) -> ClassMarks:
    """The marks of a paved runway of ``runway_class`` with landing distance available ``lda_m``."""
    if runway_class == "precision":
        return ClassMarks(aiming_point=True, touchdown_zone=True, side_stripes=True)
    if runway_class == "non-precision":
        return ClassMarks(aiming_point=True, touchdown_zone=False, side_stripes=False)
    if runway_class == "non-instrument":
        return ClassMarks(aiming_point=lda_m >= AIMING_POINT_NON_INSTRUMENT_LDA_M, touchdown_zone=False,
                          side_stripes=False)
    raise ValueError(f"runway_class must be one of non-instrument, non-precision, precision; got {runway_class!r}")
