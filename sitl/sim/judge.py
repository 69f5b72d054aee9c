"""Judging a run: the scenario's ``expect:`` criteria evaluated on the record, and the one
:class:`~sitl.sim.result.RunResult` built from every part of the run (what happens is kept apart
from how it is judged, as in CARLA's scenario_runner)."""

from __future__ import annotations

from typing import Any

from sitl.sim.outcome import evaluate_criteria, touchdown_zone_m
from sitl.sim.result import CameraInfo, Criterion, RunResult, RunwayInfo
from sitl.sim.runner import FlightRecord
from sitl.world.model import World
from sitl.world.setup import Prepared

# Without an ``expect: outcome``, a run still fails when it crashed, landed unsafely, ran out of time or was stopped.
BAD_OUTCOMES = ("crash", "hard-landing", "runway-excursion", "undershoot", "timeout", "stopped")


def runway_info(world: World) -> RunwayInfo:
    rw = world.runway
    return RunwayInfo(
        airport=rw.airport, designator=rw.designator, heading_deg=round(rw.heading_deg, 4),
        length_m=round(rw.length_m, 2), width_m=round(rw.width_m, 2), elevation_m=round(rw.elevation_m, 2),
        threshold_lat_deg=rw.threshold_lat_deg, threshold_lon_deg=rw.threshold_lon_deg,
        displaced_threshold_m=round(rw.displaced_threshold_m, 2), touchdown_zone_m=round(touchdown_zone_m(world), 2),
        source=rw.source, assumptions=list(rw.assumptions),
    )


def criteria_for(prep: Prepared, record: FlightRecord, decision: str | None) -> list[Criterion]:
    """Every criterion of the scenario, plus the default one (not crashed, not timed out) when the
    scenario names no outcome: a crash is never a pass."""
    sc = prep.scenario
    outcome = record.stop.reason
    m = record.monitor
    out = [Criterion(**c) for c in evaluate_criteria(sc.expect, prep.world, outcome, m.touchdown,
                                                     m.glideslope_summary())]
    if sc.expect.outcome is None:
        out.insert(0, Criterion(name="safe_ending", passed=outcome not in BAD_OUTCOMES,
                                expected=f"not {' or '.join(BAD_OUTCOMES)}", actual=outcome))
    if sc.expect.min_terrain_clearance_m is not None:
        actual = (record.terrain or {}).get("min_clearance_m")
        want = sc.expect.min_terrain_clearance_m
        out.append(Criterion(name="terrain_clearance", passed=actual is not None and actual >= want,
                             expected=f">= {want} m above the terrain (over 1 km from the runways, or after a "
                             "go-around)",
                             actual=actual if actual is not None else "never over 1 km from the runways in flight"))
    if sc.expect.decision is not None:
        actual = decision or "none"
        out.append(Criterion(name="vision_decision", passed=actual == sc.expect.decision,
                             expected=sc.expect.decision, actual=actual))
    return out


def build_result(prep: Prepared, record: FlightRecord, vision: dict[str, Any] | None = None,
                 camera: CameraInfo | None = None, live: dict[str, Any] | None = None) -> RunResult:
    sc = prep.scenario
    m = record.monitor
    decision = ((vision or {}).get("decision") or {}).get("action")
    criteria = criteria_for(prep, record, decision)
    td = m.touchdown
    return RunResult(
        scenario=sc.name, seed=sc.seed, runway=runway_info(prep.world), mission=prep.mission_source,
        outcome=record.stop.reason, reason=record.stop.detail, sim_time_s=round(record.stats.sim_s, 4),
        touchdown=td.as_dict() if td else None, touchdowns=m.touchdowns, glideslope=m.glideslope_summary(),
        go_around=m.go_around_summary(), phases=record.phases,
        events=[{"time_s": e.time_s, "kind": e.kind, "text": e.text} for e in record.autopilot.events],
        wind=record.wind, mavlink=record.mavlink, criteria=criteria, passed=all(c.passed for c in criteria),
        stopped=record.stop.detail.split(" ", 1)[0] if record.stop.reason == "stopped" else None,
        camera=camera, vision=vision, live=live, pacing=record.pacing, terrain=record.terrain,
    )
