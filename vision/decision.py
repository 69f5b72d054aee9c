"""Land or abort at the decision height, from the recent detections.

At the decision height the aircraft LANDs only if, over the last ``window_frames`` frames, the
runway was found often enough (detected or tracked with a sideline measured) with enough
confidence (which counts the sides measured), and the estimated lateral offset and heading
error (medians over the window, robust to a stray frame) are within limits; otherwise it ABORTs
(goes around). Every failed condition is listed, so a go-around can be explained afterwards.

The window must be recent and stable. Recent: a detection older than ``max_window_s`` before the
decision (by the telemetry time it came with) is not part of the window but counts as a missing
frame, so a pipeline that stopped seeing frames cannot land on what it saw long before. Stable:
the offsets (and headings) in the window must agree, their median absolute deviation from the
median within ``max_offset_mad_m`` (``max_heading_mad_deg``); a filter coasting away from the
runway shows as a drifting estimate even when its median still looks acceptable.

Which runway is tracked (with a :class:`vision.layout.RunwayLayout` whose neighbours are given, and
GNSS). The module measures ``o``, its lateral offset from the runway it sees (+ right of that
runway's centreline); GNSS against the intended runway's surveyed threshold gives ``t``, the
aircraft's offset from the *intended* centreline (telemetry ``gnss_lateral_offset_m``). The
centreline of the runway seen then lies at ``p = t - o`` right of the intended one. Of the intended
runway (at 0) and the layout's parallel neighbours (at their ``lateral_offset_m`` = d), the runway
seen is the one nearest ``p`` (median over the window's frames with both values): when that is a
neighbour, i.e. ``|p - d| < |p|`` (``p`` beyond half the spacing towards it), the decision aborts,
"wrong runway". Why this rule: a map error ``e`` in the autopilot moves the aircraft by ``e`` off
the intended centreline (GNSS sees it: ``t = e``), while ``o`` is the offset from whatever runway is
ahead. With ``e`` equal to a parallel spacing d the neighbour is straight ahead: ``o ~ 0``, ``p ~ d``,
wrong runway, although the offset and heading look perfect. With ``e = 30 m`` at a single runway,
``t ~ 30``, ``o ~ 30``, ``p ~ 0``: the right runway, too far off (the lateral offset criterion). Half
the spacing (over 100 m for parallel runways) leaves room for GNSS and vision errors of metres.
Neighbours more than ``parallel_tol_deg`` off the landing direction are not candidates: seen
ahead, their heading fails the heading criterion. Without GNSS or a threshold the check is not made.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

from vision.layout import RunwayLayout, tracked_runway
from vision.types import Detection, Telemetry

__all__ = ["Action", "Decision", "DecisionConfig", "DecisionMaker", "decide"]


class Action(StrEnum):
    LAND = "land"
    ABORT = "abort"


@dataclass(frozen=True)
class DecisionConfig:
    decision_height_m: float = 30.0
    window_frames: int = 15
    min_found_fraction: float = 0.8  # of the window's frames with the runway found
    min_confidence: float = 0.6  # mean confidence over the window
    max_lateral_offset_m: float = 5.0
    max_heading_error_deg: float = 5.0
    require_estimate: bool = True  # no offset/heading estimate in the window -> abort
    max_window_s: float | None = 3.0  # window detections older than this before the decision are dropped
    max_offset_mad_m: float | None = 2.0  # median absolute deviation of the window's offsets
    max_heading_mad_deg: float | None = 2.0
    parallel_tol_deg: float = 10.0  # layout neighbours within this of the landing direction are parallel

    def __post_init__(self) -> None:
        if self.window_frames < 1:
            raise ValueError(f"window_frames must be >= 1, got {self.window_frames}")
        if not 0 <= self.min_found_fraction <= 1 or not 0 <= self.min_confidence <= 1:
            raise ValueError("min_found_fraction and min_confidence must be in [0, 1]")
        if self.decision_height_m < 0 or self.max_lateral_offset_m < 0 or self.max_heading_error_deg < 0:
            raise ValueError("decision_height_m and the limits must be >= 0")
        for name in ("max_window_s", "max_offset_mad_m", "max_heading_mad_deg"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise ValueError(f"{name} must be None or > 0, got {v}")


@dataclass(frozen=True)
class Decision:
    """The decision and why. Statistics are over the window of detections used."""

    action: Action
    reasons: tuple[str, ...]
    frame_index: int
    height_m: float | None
    found_fraction: float
    mean_confidence: float
    lateral_offset_m: float | None
    heading_error_deg: float | None

    @property
    def land(self) -> bool:
        return self.action is Action.LAND


def _found(d: Detection) -> bool:
    """Detected or tracked with a sideline measured (one is enough to be found: a one-sided frame's
    confidence is at most half, and the confidence criterion weighs that)."""
    return d.found and (d.left is not None or d.right is not None)


def _mad(xs: Sequence[float], med: float) -> float:
    return statistics.median(abs(x - med) for x in xs)


# Comparisons allow this much float noise (a mean of window values that is exactly the threshold
# must not fail by 1e-16); beyond it a failing value always prints apart from its threshold.
_EPS = 1e-9


def _versus(value: float, limit: float, digits: int, percent: bool = False) -> tuple[str, str]:
    """``value`` and ``limit`` formatted with at least ``digits`` decimals and as many more (up to
    10) as it takes for them to print differently: a failing value is never shown rounded onto its
    threshold ("0.60 < 0.60"). ``percent`` prints fractions as percentages."""
    k = 100.0 if percent else 1.0
    sfx = "%" if percent else ""
    for d in range(digits, 11):
        a, b = f"{value * k:.{d}f}", f"{limit * k:.{d}f}"
        if a != b:
            break
    return a + sfx, b + sfx


def decide(history: Sequence[Detection], config: DecisionConfig, height_m: float | None = None,
           times_s: Sequence[float | None] | None = None, now_s: float | None = None,
           crabs_deg: Sequence[float | None] | None = None, gnss_offsets_m: Sequence[float | None] | None = None,
           layout: RunwayLayout | None = None) -> Decision:
    """Decide from the last ``config.window_frames`` detections of ``history`` (oldest first).

    ``times_s``: the time of each detection of ``history`` (None where unknown) and ``now_s`` the
    time of the decision; with both, detections older than ``config.max_window_s`` are left out.
    ``gnss_offsets_m``: per detection, the aircraft's GNSS offset from the intended centreline (None
    where unknown); with ``layout``, the runway tracked is checked (module docstring).
    """
    win = list(history)[-config.window_frames:]
    gnss_of = {}
    if gnss_offsets_m is not None:
        for d, g in zip(win, list(gnss_offsets_m)[-config.window_frames:], strict=False):
            gnss_of[id(d)] = g
    # In a crosswind the aircraft crabs: what must be aligned with the runway is the ground track,
    # so the heading error is judged less the crab angle (heading minus track, from GNSS).
    crab_of = {}
    if crabs_deg is not None:
        for d, c in zip(win, list(crabs_deg)[-config.window_frames:], strict=False):
            crab_of[id(d)] = c or 0.0
    stale = 0
    if times_s is not None and now_s is not None and config.max_window_s is not None:
        ts = list(times_s)[-config.window_frames:]
        if len(ts) != len(win):
            raise ValueError(f"times_s has {len(list(times_s))} entries for {len(list(history))} detections")
        keep = [t is None or now_s - t <= config.max_window_s + 1e-9 for t in ts]
        stale = len(win) - sum(keep)
        win = [d for d, k in zip(win, keep, strict=True) if k]
    if not win:
        return Decision(Action.ABORT, ("no detections",), -1, height_m, 0.0, 0.0, None, None)
    n = len(win)
    found = sum(_found(d) for d in win) / config.window_frames  # missing frames count as not found
    conf = sum(d.confidence for d in win) / config.window_frames
    offs = [d.lateral_offset_m for d in win if _found(d) and d.lateral_offset_m is not None]
    heads = [d.heading_error_deg - crab_of.get(id(d), 0.0) for d in win
             if _found(d) and d.heading_error_deg is not None]
    off = statistics.median(offs) if offs else None
    head = statistics.median(heads) if heads else None
    reasons = []
    wrong = _wrong_runway(win, gnss_of, layout, config)
    if wrong:
        reasons.append(wrong)
    if stale:
        reasons.append(f"{stale} of the window's frames older than {config.max_window_s:g} s")
    elif n < config.window_frames:
        reasons.append(f"only {n} of {config.window_frames} frames seen")
    if found < config.min_found_fraction - _EPS:
        a, b = _versus(found, config.min_found_fraction, 0, percent=True)
        reasons.append(f"runway found in {a} of frames < {b}")
    if conf < config.min_confidence - _EPS:
        a, b = _versus(conf, config.min_confidence, 2)
        reasons.append(f"mean confidence {a} < {b}")
    if off is None or head is None:
        if config.require_estimate:
            reasons.append("no lateral offset / heading estimate (telemetry or sidelines missing)")
    else:
        if abs(off) > config.max_lateral_offset_m + _EPS:
            a, b = _versus(abs(off), config.max_lateral_offset_m, 1)
            reasons.append(f"lateral offset {'-' if off < 0 else '+'}{a} m beyond +-{b} m")
        if abs(head) > config.max_heading_error_deg + _EPS:
            a, b = _versus(abs(head), config.max_heading_error_deg, 1)
            reasons.append(f"heading error {'-' if head < 0 else '+'}{a} deg beyond +-{b} deg")
        if config.max_offset_mad_m is not None and (mad := _mad(offs, off)) > config.max_offset_mad_m + _EPS:
            a, b = _versus(mad, config.max_offset_mad_m, 1)
            reasons.append(f"lateral offset unstable: MAD {a} m > {b} m")
        if config.max_heading_mad_deg is not None and (mad := _mad(heads, head)) > config.max_heading_mad_deg + _EPS:
            a, b = _versus(mad, config.max_heading_mad_deg, 1)
            reasons.append(f"heading error unstable: MAD {a} deg > {b} deg")
    action = Action.ABORT if reasons else Action.LAND
    return Decision(action, tuple(reasons) or ("all criteria met",), win[-1].frame_index, height_m, found, conf,
                    off, head)


def _wrong_runway(win: Sequence[Detection], gnss_of: dict[int, float | None], layout: RunwayLayout | None,
                  config: DecisionConfig) -> str | None:
    """The "wrong runway" reason when the runway tracked is a parallel neighbour (module docstring)."""
    if layout is None or not layout.neighbours:
        return None
    seen = [g - d.lateral_offset_m for d in win
            if _found(d) and d.lateral_offset_m is not None and (g := gnss_of.get(id(d))) is not None]
    if not seen:
        return None
    p = statistics.median(seen)
    nb = tracked_runway(p, layout, config.parallel_tol_deg)
    if nb is None:
        return None
    return (f"wrong runway: the runway tracked lies {p:+.0f} m from the intended centreline (GNSS less the "
            f"measured offset), nearer {nb.designator} at {nb.lateral_offset_m:+.0f} m than the intended one")


class DecisionMaker:
    """Keeps the recent detections (with the telemetry time each came with) and decides once, when
    the height first reaches the decision height (returns None before, and None after the decision
    has been made)."""

    def __init__(self, config: DecisionConfig | None = None, layout: RunwayLayout | None = None) -> None:
        self.config = config or DecisionConfig()
        self.layout = layout
        self.gnss_offsets_m: deque[float | None] = deque(maxlen=self.config.window_frames)
        self.history: deque[Detection] = deque(maxlen=self.config.window_frames)
        self.times_s: deque[float | None] = deque(maxlen=self.config.window_frames)
        self.crabs_deg: deque[float | None] = deque(maxlen=self.config.window_frames)
        self.decision: Decision | None = None

    def update(self, detection: Detection, telemetry: Telemetry | None) -> Decision | None:
        self.history.append(detection)
        self.times_s.append(None if telemetry is None else telemetry.time_s)
        self.crabs_deg.append(None if telemetry is None else telemetry.crab_deg)
        self.gnss_offsets_m.append(None if telemetry is None else telemetry.gnss_lateral_offset_m)
        if self.decision is not None or telemetry is None:
            return None
        h = telemetry.height_above_runway_m
        if h is None or not math.isfinite(h) or h > self.config.decision_height_m:
            return None
        self.decision = decide(self.history, self.config, h, self.times_s, telemetry.time_s, self.crabs_deg,
                               self.gnss_offsets_m, self.layout)
        return self.decision
