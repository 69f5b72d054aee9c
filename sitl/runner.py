"""Running a scenario: validate everything first (nothing written on bad input), then build the
world, the mission, JSBSim and the autopilot, fly in lockstep, and judge the record.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot_stub import mission as ms
from autopilot_stub.autopilot import Autopilot, AutopilotParams
from autopilot_stub.endpoint import Endpoint, MemoryPipe, UdpServer
from autopilot_stub.guidance import Phase
from autopilot_stub.mavlink_link import AutopilotLink, allow_unsigned
from autopilot_stub.state import AircraftState, Controls
from sitl import world as wd
from sitl.companion import ScriptedCompanion
from sitl.errors import InputError
from sitl.flight import KT, FlightModel
from sitl.loop import LockstepLoop, LoopConfig, LoopStats
from sitl.missions import approach_mission, flat_terrain, runway_from_mission
from sitl.outcome import Monitor, evaluate_criteria, touchdown_zone_m
from sitl.scenario import Scenario, load_scenario


@dataclass(frozen=True)
class Prepared:
    """A validated scenario with everything it refers to resolved."""

    scenario: Scenario
    source: Path
    world: wd.World
    mission: ms.Mission
    mission_source: str  # "generated" or the file it came from
    start_index: int  # the mission item the autopilot starts on
    on_ground: bool


def prepare(path: str | Path, overrides: dict | None = None) -> Prepared:
    """Load and check a scenario and everything it names. Raises InputError; writes nothing."""
    scenario = load_scenario(path, overrides)
    source = Path(path)
    return prepare_scenario(scenario, source)


def prepare_scenario(scenario: Scenario, source: Path) -> Prepared:
    mission_file: ms.Mission | None = None
    mission_path = ""
    if scenario.mission:
        p = wd.scenario_relative(scenario.mission, source)
        if not p.is_file():
            raise InputError(str(source), "mission", f"no such mission file: {scenario.mission}")
        try:
            mission_file = ms.load_mission(p)
        except ms.MissionError as exc:
            raise InputError(str(p), f"item {exc.index}" if exc.index is not None else "", exc.message) from None
        mission_path = str(p)

    if scenario.runway_geometry is not None:
        g = scenario.runway_geometry
        runway = wd.Runway(
            airport=g.name, designator=g.designator, opposite_designator="",
            threshold_lat_deg=g.threshold_lat_deg, threshold_lon_deg=g.threshold_lon_deg,
            elevation_m=g.elevation_m, heading_deg=g.heading_deg, length_m=g.length_m, width_m=g.width_m,
            displaced_threshold_m=g.displaced_threshold_m, source="scenario",
        )
    elif scenario.airport is not None and scenario.runway is not None:
        runway = wd.runway_from_ourairports(scenario.airport, scenario.runway, str(source))
    else:
        assert mission_file is not None
        runway = _runway_from_mission(mission_file, scenario, mission_path)
    world = wd.World(runway)

    if mission_file is None:
        mission = approach_mission(world, scenario.approach)
        start_index, on_ground = 2, False
        mission_source = "generated"
    else:
        mission = mission_file
        mission_source = mission_path
        first_nav = next(i for i, it in enumerate(mission.items) if i > 0 and it.is_nav)
        on_ground = mission.items[first_nav].command == ms.NAV_TAKEOFF
        start_index = first_nav if on_ground else first_nav + 1
        if not on_ground and start_index >= len(mission):
            raise InputError(mission_path, "", "an airborne start needs at least two NAV items")
    return Prepared(scenario, source, world, mission, mission_source, start_index, on_ground)


def _runway_from_mission(mission: ms.Mission, scenario: Scenario, path: str) -> wd.Runway:
    try:
        return runway_from_mission(mission, scenario.approach.aim_point_m, name=Path(path).stem.upper())
    except ms.MissionError as exc:
        raise InputError(path, "", exc.message) from None


def autopilot_params(sc: Scenario) -> AutopilotParams:
    a = sc.approach
    return AutopilotParams(
        approach_speed_m_s=a.approach_speed_m_s,
        glideslope_deg=a.glideslope_deg,
        flare_height_m=a.flare_height_m,
        decision_height_m=a.decision_height_m,
        missed_approach_height_m=a.missed_approach_height_m,
        glide_path_from_mission=a.glide_path == "mission",
    )


def wind_ned_m_s(sc: Scenario, world: wd.World) -> tuple[float, float]:
    """The steady wind as air velocity (north, east): where it blows to."""
    w = sc.wind
    if w.crosswind_kt is not None:
        speed = abs(w.crosswind_kt) * KT
        from_deg = world.runway.heading_deg + (90.0 if w.crosswind_kt >= 0 else -90.0)
    else:
        speed, from_deg = w.speed_kt * KT, w.from_deg
    to = math.radians(from_deg + 180.0)
    return speed * math.cos(to), speed * math.sin(to)


@dataclass
class Gust:
    time_s: float
    north_m_s: float
    east_m_s: float
    rise_s: float
    hold_s: float
    decay_s: float


def gust_schedule(sc: Scenario, world: wd.World, rng: np.random.Generator) -> list[Gust]:
    """Discrete (1 - cos) gusts at random times (mean every 15 s), along the wind +-20 deg, of
    50-100 % of the scenario's gust speed."""
    if sc.wind.gust_kt <= 0:
        return []
    n, e = wind_ned_m_s(sc, world)
    base = math.atan2(e, n) if (n or e) else math.radians(world.runway.heading_deg + 180.0)
    out, t = [], 0.0
    while True:
        t += float(rng.exponential(15.0)) + 2.0
        if t > sc.limits.max_sim_time_s:
            return out
        mag = sc.wind.gust_kt * KT * float(rng.uniform(0.5, 1.0))
        ang = base + math.radians(float(rng.uniform(-20.0, 20.0)))
        out.append(Gust(round(t, 3), mag * math.cos(ang), mag * math.sin(ang),
                        float(rng.uniform(0.8, 2.0)), float(rng.uniform(0.5, 2.0)), float(rng.uniform(0.8, 2.0))))


@dataclass(frozen=True)
class LiveOptions:
    """Live mode: MAVLink on a UDP port for outside peers (a ground station, the onboard module),
    the loop paced to the wall clock."""

    host: str = "127.0.0.1"
    port: int = 14550
    signing_key: bytes | None = None
    speedup: float = 1.0
    video_stream: dict | None = None


@dataclass
class RunOutput:
    result: dict
    trajectory: dict[str, list]
    mission: ms.Mission
    stats: LoopStats


TRAJECTORY_COLUMNS = (
    "time_s", "phase", "lat_deg", "lon_deg", "alt_msl_m", "along_track_m", "cross_track_m", "height_m",
    "airspeed_m_s", "groundspeed_m_s", "climb_rate_m_s", "roll_deg", "pitch_deg", "heading_deg",
    "elevator", "aileron", "rudder", "throttle", "speedbrake", "flap", "brake",
    "wind_north_m_s", "wind_east_m_s", "wind_down_m_s", "glide_deviation_deg",
)


def execute(
    prep: Prepared,
    frame_hooks: list | None = None,
    tlog_path: Path | None = None,
    live: LiveOptions | None = None,
    companion_factory=None,
    before_clock=None,
) -> RunOutput:
    """Fly a prepared scenario and judge it: in lockstep by default, or paced to the wall clock
    with MAVLink on UDP when ``live`` is given. The vehicle's MAVLink traffic is logged to
    ``tlog_path`` when given (the CLI puts it in the run folder as telemetry.tlog).

    ``companion_factory(transport, clock)`` makes what sits in the companion's seat of the
    in-memory MAVLink pipe (an object with ``update(time_s)``); by default the scripted companion.
    ``before_clock(state)`` runs once with the initial state, before the live clock starts (live
    mode warms the renderer with it, so the first frame does not put the run seconds behind).
    """
    sc = prep.scenario
    world = prep.world
    rng = np.random.default_rng(sc.seed)
    jsbsim_seed = int(rng.integers(1, 2**31 - 1))
    fm = FlightModel(sc.aircraft.model)
    ap = Autopilot(prep.mission, autopilot_params(sc), terrain_msl_m=flat_terrain(world.runway.elevation_m))
    start = prep.mission.items[prep.start_index - 1] if not prep.on_ground else prep.mission.home
    if prep.on_ground:
        rwy_heading = world.runway.heading_deg
        fm.initialise_on_ground(world.runway.threshold_lat_deg, world.runway.threshold_lon_deg,
                                world.runway.elevation_m, rwy_heading, jsbsim_seed)
        controls = Controls(brake=0.0)
    else:
        nxt = prep.mission.items[prep.start_index]
        nxt_nav = nxt if nxt.is_nav else prep.mission.items[next(
            i for i in range(prep.start_index, len(prep.mission)) if prep.mission.items[i].is_nav)]
        from autopilot_stub.geo import bearing_deg
        heading = bearing_deg(start.lat_deg, start.lon_deg, nxt_nav.lat_deg, nxt_nav.lon_deg)
        landing = nxt_nav.command == ms.NAV_LAND or any(
            it.command == ms.DO_LAND_START for it in prep.mission.items[:prep.start_index + 1])
        speed = sc.approach.approach_speed_m_s if landing else ap.params.cruise_speed_m_s
        flap = ap.params.land_flap if landing else 0.0
        gamma = -sc.approach.glideslope_deg if nxt_nav.command == ms.NAV_LAND else 0.0
        alt = start.alt_msl_m(prep.mission.home.alt_m)
        trim = fm.initialise_airborne(start.lat_deg, start.lon_deg, alt, world.runway.elevation_m,
                                      heading, speed, gamma, flap, jsbsim_seed)
        if not trim.converged:
            raise RuntimeError(f"could not trim the aircraft at {speed:.1f} m/s on a {gamma:.1f} deg path")
        controls = Controls(elevator=trim.elevator, throttle=trim.throttle, speedbrake=trim.speedbrake, flap=flap)
    # The atmosphere after the trim: run_ic() and trimming reset the wind (see specs/jsbsim.md).
    wn, we = wind_ned_m_s(sc, world)
    fm.set_wind(wn, we)
    wind_kt = math.hypot(wn, we) / KT
    fm.set_turbulence(sc.wind.turbulence, wind_kt)
    gusts = gust_schedule(sc, world, rng)

    state0 = fm.state()
    if prep.on_ground:
        ap.begin_takeoff(state0)
        ap.current = prep.start_index
    else:
        ap.engage(state0, prep.start_index, controls)

    companion = None
    if live is None:
        # MAVLink between the vehicle and the companion's seat, as encoded bytes in memory.
        vehicle_pipe, companion_pipe = MemoryPipe.pair()
        vehicle = Endpoint(vehicle_pipe, 1, 1, tlog_path=tlog_path, clock=lambda: fm.time_s)
        if companion_factory is not None:
            companion = companion_factory(companion_pipe, lambda: fm.time_s)
        else:
            companion = ScriptedCompanion(Endpoint(companion_pipe, 1, 191, clock=lambda: fm.time_s),
                                          go_around_at_height_m=sc.approach.go_around_at_height_m)
    else:
        vehicle = Endpoint(UdpServer(live.host, live.port), 1, 1, tlog_path=tlog_path, clock=lambda: fm.time_s)
        if live.signing_key is not None:
            vehicle.setup_signing(live.signing_key, allow_unsigned)
    link = AutopilotLink(vehicle, ap, video_stream=live.video_stream if live else None)
    if before_clock is not None:
        before_clock(state0)
    wall0 = time.monotonic()
    lag_s: list[float] = []  # live: how far the wall clock is ahead of the schedule, per tick

    def mavlink_hook(s: AircraftState, c: Controls) -> None:
        link.update(s, c)
        if companion is not None:
            companion.update(s.time_s)
        if live is not None:  # pace to the wall clock; a late tick runs at once (the schedule is absolute)
            ahead = s.time_s / live.speedup - (time.monotonic() - wall0)
            lag_s.append(max(0.0, -ahead))
            if ahead > 0:
                time.sleep(ahead)

    monitor = Monitor(world, ap)
    traj: dict[str, list] = {c: [] for c in TRAJECTORY_COLUMNS}
    record_every = max(1, round(50 / sc.record_hz))
    tick_count = [0]

    def record(s: AircraftState, c: Controls) -> None:
        tick_count[0] += 1
        if (tick_count[0] - 1) % record_every:
            return
        rwy = world.geodetic_to_runway(s.lat_deg, s.lon_deg, s.alt_msl_m)
        wind = fm.total_wind_ned_m_s()
        dev = ap.glide.deviation_deg(ap.e, ap.n, s.alt_msl_m) if ap.glide and ap.phase is Phase.FINAL else math.nan
        row = (
            s.time_s, ap.phase.value, s.lat_deg, s.lon_deg, s.alt_msl_m, rwy[0], rwy[1], rwy[2],
            s.airspeed_m_s, s.groundspeed_m_s, -s.vel_down_m_s, math.degrees(s.roll_rad),
            math.degrees(s.pitch_rad), math.degrees(s.yaw_rad) % 360.0,
            c.elevator, c.aileron, c.rudder, c.throttle, c.speedbrake, c.flap, c.brake,
            wind[0], wind[1], wind[2], dev,
        )
        for name, value in zip(TRAJECTORY_COLUMNS, row, strict=True):
            traj[name].append(value if isinstance(value, str) else float(value))

    pending = list(gusts)

    def gust_hook(s: AircraftState, c: Controls) -> None:
        while pending and s.time_s >= pending[0].time_s:
            g = pending.pop(0)
            fm.start_gust(g.north_m_s, g.east_m_s, g.rise_s, g.hold_s, g.decay_s)

    loop = LockstepLoop(
        fm, ap,
        LoopConfig(camera_hz=sc.camera.fps if frame_hooks else None, max_sim_time_s=sc.limits.max_sim_time_s),
        on_fdm_step=[monitor.on_fdm_step],
        on_tick=[gust_hook, mavlink_hook, monitor.on_tick, record],
        on_frame=list(frame_hooks or []),
    )
    try:
        stop, stats = loop.run(controls)
    finally:
        vehicle.close()
    outcome = stop.reason
    if outcome == "landed" and monitor.go_around_time_s is not None:
        outcome = "landed"  # a go-around that still touched down stays a landing: criteria judge it
    glide = monitor.glideslope_summary()
    td = monitor.touchdown
    criteria = evaluate_criteria(sc.expect, world, outcome, td, glide)
    result = {
        "scenario": sc.name,
        "seed": sc.seed,
        "runway": {
            "airport": world.runway.airport, "designator": world.runway.designator,
            "heading_deg": round(world.runway.heading_deg, 4), "length_m": round(world.runway.length_m, 2),
            "width_m": round(world.runway.width_m, 2), "elevation_m": round(world.runway.elevation_m, 2),
            "threshold_lat_deg": world.runway.threshold_lat_deg, "threshold_lon_deg": world.runway.threshold_lon_deg,
            "displaced_threshold_m": round(world.runway.displaced_threshold_m, 2),
            "touchdown_zone_m": round(touchdown_zone_m(world), 2),
            "source": world.runway.source, "assumptions": list(world.runway.assumptions),
        },
        "mission": prep.mission_source,
        "outcome": outcome,
        "reason": stop.detail,
        "sim_time_s": round(stats.sim_s, 4),
        "touchdown": td.as_dict() if td else None,
        "touchdowns": monitor.touchdowns,
        "glideslope": glide,
        "go_around": monitor.go_around_summary(),
        "phases": _phases(ap, stats.sim_s),
        "events": [{"time_s": e.time_s, "kind": e.kind, "text": e.text} for e in ap.events],
        "wind": {
            "north_m_s": round(wn, 4), "east_m_s": round(we, 4), "speed_kt": round(wind_kt, 3),
            "turbulence": sc.wind.turbulence, "gusts": [g.__dict__ for g in gusts if g.time_s <= stats.sim_s],
        },
        "mavlink": {
            "commands": [c.__dict__ | {"source": list(c.source)} for c in link.commands],
            "vehicle": vehicle.counters.__dict__,
            "companion_go_around_sent_at_s": getattr(companion, "sent_at_s", []),
            "rejected": [list(r) for r in vehicle.rejections[:100]],
        },
        "criteria": criteria,
        "passed": all(c["passed"] for c in criteria),
    }
    if live is not None:
        result["pacing"] = _lag_summary(lag_s)
    return RunOutput(result, traj, prep.mission, stats)


def _lag_summary(lag_s: list[float]) -> dict[str, float | int]:
    """How well a live run kept to the wall clock: the lag (s) behind the schedule over the
    autopilot ticks. Keeping real time means a lag that stays small and does not grow."""
    v = np.asarray(lag_s, float) if lag_s else np.zeros(1)
    return {"ticks": len(lag_s), "lag_s_median": float(np.median(v)), "lag_s_p99": float(np.percentile(v, 99)),
            "lag_s_max": float(v.max()), "lag_s_final": float(v[-1]),
            "ticks_late_over_0_1_s": int((v > 0.1).sum())}


def _phases(ap: Autopilot, end_s: float) -> list[dict]:
    spans: list[dict] = []
    for e in ap.events:
        if e.kind != "phase":
            continue
        name = e.text.split("-> ")[-1] if "->" in e.text else e.text
        if spans:
            spans[-1]["end_s"] = e.time_s
        spans.append({"phase": name, "start_s": e.time_s, "end_s": None})
    if spans:
        spans[-1]["end_s"] = round(end_s, 4)
    return spans
