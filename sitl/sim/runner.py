"""Flying a prepared scenario: build JSBSim and the autopilot, put a companion on the MAVLink
link, fly in lockstep (or paced to the wall clock in live mode) and record what happened.

Judging the record is :mod:`sitl.sim.judge`'s job; this module only flies and watches.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autopilot_stub import mission as ms
from autopilot_stub.autopilot import Autopilot
from autopilot_stub.endpoint import Endpoint, MemoryPipe, UdpServer
from autopilot_stub.geo import bearing_deg
from autopilot_stub.guidance import Phase
from autopilot_stub.mavlink_link import AutopilotLink, allow_unsigned
from autopilot_stub.state import AircraftState, Controls
from sitl.errors import InjectedFault, InputError
from sitl.sim.companion import ScriptedCompanion
from sitl.sim.flight import KT, FlightModel
from sitl.sim.ground import ClearanceWatch, TerrainUnderAircraft
from sitl.sim.loop import LockstepLoop, LoopConfig, LoopStats, Stop
from sitl.sim.outcome import Monitor
from sitl.sim.wind import Gust, gust_schedule, wind_ned_m_s
from sitl.world.missions import flat_terrain
from sitl.world.model import World
from sitl.world.setup import Prepared, autopilot_params

FAULT_ENV = "RUNWAY_SITL_FAULT"  # "sim:SECONDS": raise an internal error at that simulated time (tests)


@dataclass(frozen=True)
class LiveOptions:
    """Live mode: MAVLink on a UDP port for outside peers (a ground station, the onboard module),
    the loop paced to the wall clock."""

    host: str = "127.0.0.1"
    port: int = 14550
    signing_key: bytes | None = None
    speedup: float = 1.0
    video_stream: dict | None = None


TRAJECTORY_COLUMNS = (
    "time_s", "phase", "lat_deg", "lon_deg", "alt_msl_m", "along_track_m", "cross_track_m", "height_m",
    "airspeed_m_s", "groundspeed_m_s", "climb_rate_m_s", "roll_deg", "pitch_deg", "heading_deg",
    "elevator", "aileron", "rudder", "throttle", "speedbrake", "flap", "brake",
    "wind_north_m_s", "wind_east_m_s", "wind_down_m_s", "glide_deviation_deg",
)


@dataclass
class FlightRecord:
    """What a flight did, before it is judged."""

    stop: Stop
    stats: LoopStats
    monitor: Monitor
    autopilot: Autopilot
    trajectory: dict[str, list]
    mission: ms.Mission
    wind: dict[str, Any]
    mavlink: dict[str, Any]
    pacing: dict[str, Any] | None = None
    phases: list[dict] = field(default_factory=list)
    terrain: dict[str, Any] | None = None  # the ground flown over and the clearance kept (runs with terrain)


def execute(
    prep: Prepared,
    frame_hooks: list | None = None,
    tlog_path: Path | None = None,
    live: LiveOptions | None = None,
    companion_factory: Callable | None = None,
    before_clock: Callable[[AircraftState], None] | None = None,
    stop_requested: Callable[[], str | None] | None = None,
) -> FlightRecord:
    """Fly a prepared scenario: in lockstep by default, or paced to the wall clock with MAVLink on
    UDP when ``live`` is given. The vehicle's MAVLink traffic is logged to ``tlog_path`` when given.

    ``companion_factory(transport, clock)`` makes what sits in the companion's seat of the
    in-memory MAVLink pipe (an object with ``update(time_s)``); by default the scripted companion.
    ``before_clock(state)`` runs once with the initial state, before the live clock starts (live
    mode warms the renderer with it). ``stop_requested()`` is asked every autopilot tick; a reason
    it returns (e.g. "SIGTERM") ends the run as "stopped", with what was flown kept.
    """
    sc, world = prep.scenario, prep.world
    rng = np.random.default_rng(sc.seed)
    jsbsim_seed = int(rng.integers(1, 2**31 - 1))
    fm = FlightModel(sc.aircraft.model)
    ground = prep.ground if prep.ground is not None and prep.ground.terrain is not None else None
    under = TerrainUnderAircraft(world, ground) if ground is not None else None
    # The autopilot's terrain frames and JSBSim's wheels refer to the same grid.
    terrain_model = under.elevation_msl_m if under is not None else flat_terrain(world.runway.elevation_m)
    ap = Autopilot(prep.mission, autopilot_params(sc), terrain_msl_m=terrain_model)
    controls = _place(prep, fm, ap, jsbsim_seed, terrain_model)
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

    vehicle, companion = _mavlink_ends(prep, fm, tlog_path, live, companion_factory)
    link = AutopilotLink(vehicle, ap, video_stream=live.video_stream if live else None)
    if before_clock is not None:
        before_clock(state0)
    pacer = _Pacer(live.speedup) if live is not None else None

    def mavlink_hook(s: AircraftState, c: Controls) -> None:
        link.update(s, c)
        if companion is not None:
            companion.update(s.time_s)
        if pacer is not None:
            pacer.wait_for(s.time_s)

    monitor = Monitor(world, ap)
    recorder = _TrajectoryRecorder(world, fm, ap, max(1, round(50 / sc.record_hz)))
    on_tick = [_GustHook(fm, gusts), mavlink_hook, monitor.on_tick, recorder]
    watch = None
    if ground is not None or sc.expect.min_terrain_clearance_m is not None:
        watch = ClearanceWatch(world, ground, ap)
        on_tick.append(watch)
    if stop_requested is not None:
        on_tick.append(_StopHook(stop_requested))
    fault = _fault_hook(sc.seed)
    if fault is not None:
        on_tick.append(fault)
    loop = LockstepLoop(
        fm, ap,
        LoopConfig(camera_hz=sc.camera.fps if frame_hooks else None, max_sim_time_s=sc.limits.max_sim_time_s),
        on_fdm_step=([under] if under is not None else []) + [monitor.on_fdm_step], on_tick=on_tick,
        on_frame=list(frame_hooks or []),
    )
    try:
        stop, stats = loop.run(controls)
    finally:
        vehicle.close()
    mavlink = {
        "commands": [c.__dict__ | {"source": list(c.source)} for c in link.commands],
        "vehicle": vehicle.counters.__dict__,
        "companion_go_around_sent_at_s": getattr(companion, "sent_at_s", []),
        "rejected": [list(r) for r in vehicle.rejections[:100]],
    }
    wind = {"north_m_s": round(wn, 4), "east_m_s": round(we, 4), "speed_kt": round(wind_kt, 3),
            "turbulence": sc.wind.turbulence, "gusts": [g.__dict__ for g in gusts if g.time_s <= stats.sim_s]}
    terrain = None
    if watch is not None:
        terrain = (dict(prep.ground.info) if prep.ground is not None else {"flat": True}) | watch.clearance.as_dict()
    return FlightRecord(stop, stats, monitor, ap, recorder.columns, prep.mission, wind, mavlink,
                        pacer.summary() if pacer is not None else None, _phases(ap, stats.sim_s), terrain)


def _place(prep: Prepared, fm: FlightModel, ap: Autopilot, jsbsim_seed: int,
           terrain_msl_m: Callable[[float, float], float]) -> Controls:
    """Put the aircraft where the mission starts (on the runway, or trimmed on the leg it starts
    on); the controls to start with."""
    sc, world = prep.scenario, prep.world
    if prep.on_ground:
        rw = world.runway
        fm.initialise_on_ground(rw.threshold_lat_deg, rw.threshold_lon_deg, rw.elevation_m, rw.heading_deg,
                                jsbsim_seed)
        return Controls(brake=0.0)
    items = prep.mission.items
    start = items[prep.start_index - 1]
    nxt_nav = next(items[i] for i in range(prep.start_index, len(items)) if items[i].is_nav)
    heading = bearing_deg(start.lat_deg, start.lon_deg, nxt_nav.lat_deg, nxt_nav.lon_deg)
    landing = nxt_nav.command == ms.NAV_LAND or any(
        it.command == ms.DO_LAND_START for it in items[:prep.start_index + 1])
    speed = sc.approach.approach_speed_m_s if landing else ap.params.cruise_speed_m_s
    flap = ap.params.land_flap if landing else 0.0
    gamma = -sc.approach.glideslope_deg if nxt_nav.command == ms.NAV_LAND else 0.0
    alt = start.alt_msl_m(prep.mission.home.alt_m)
    trim = fm.initialise_airborne(start.lat_deg, start.lon_deg, alt, terrain_msl_m(start.lat_deg, start.lon_deg),
                                  heading, speed, gamma, flap, jsbsim_seed)
    if not trim.converged:
        raise RuntimeError(f"could not trim the aircraft at {speed:.1f} m/s on a {gamma:.1f} deg path")
    return Controls(elevator=trim.elevator, throttle=trim.throttle, speedbrake=trim.speedbrake, flap=flap)


def _mavlink_ends(prep: Prepared, fm: FlightModel, tlog_path: Path | None, live: LiveOptions | None,
                  companion_factory: Callable | None) -> tuple[Endpoint, Any]:
    """The vehicle's MAVLink endpoint and what sits in the companion's seat (None in live mode:
    outside peers talk to the UDP port)."""
    def clock() -> float:
        return fm.time_s

    if live is not None:
        try:
            server = UdpServer(live.host, live.port)
        except OSError as exc:  # the port is taken (another autopilot) or the address is not ours
            raise InputError("--mavlink-port", f"{live.host}:{live.port}",
                             f"cannot listen there: {exc.strerror or exc}") from None
        vehicle = Endpoint(server, 1, 1, tlog_path=tlog_path, clock=clock)
        if live.signing_key is not None:
            vehicle.setup_signing(live.signing_key, allow_unsigned)
        return vehicle, None
    # MAVLink between the vehicle and the companion's seat, as encoded bytes in memory.
    vehicle_pipe, companion_pipe = MemoryPipe.pair()
    vehicle = Endpoint(vehicle_pipe, 1, 1, tlog_path=tlog_path, clock=clock)
    if companion_factory is not None:
        return vehicle, companion_factory(companion_pipe, clock)
    return vehicle, ScriptedCompanion(Endpoint(companion_pipe, 1, 191, clock=clock),
                                      go_around_at_height_m=prep.scenario.approach.go_around_at_height_m)


class _Pacer:
    """Live mode: holds each autopilot tick until its wall-clock time. A late tick runs at once
    (the schedule is absolute); the lag behind the schedule is kept for the result."""

    def __init__(self, speedup: float) -> None:
        self.speedup = speedup
        self.wall0 = time.monotonic()
        self.lag_s: list[float] = []

    def wait_for(self, sim_time_s: float) -> None:
        ahead = sim_time_s / self.speedup - (time.monotonic() - self.wall0)
        self.lag_s.append(max(0.0, -ahead))
        if ahead > 0:
            time.sleep(ahead)

    def summary(self) -> dict[str, float | int]:
        return lag_summary(self.lag_s)


def lag_summary(lag_s: list[float]) -> dict[str, float | int]:
    """How well a live run kept to the wall clock: the lag (s) behind the schedule over the
    autopilot ticks. Keeping real time means a lag that stays small and does not grow."""
    v = np.asarray(lag_s, float) if lag_s else np.zeros(1)
    return {"ticks": len(lag_s), "lag_s_median": float(np.median(v)), "lag_s_p99": float(np.percentile(v, 99)),
            "lag_s_max": float(v.max()), "lag_s_final": float(v[-1]),
            "ticks_late_over_0_1_s": int((v > 0.1).sum())}


class _TrajectoryRecorder:
    """The trajectory table, one row every ``every`` autopilot ticks."""

    def __init__(self, world: World, fm: FlightModel, ap: Autopilot, every: int) -> None:
        self.world, self.fm, self.ap, self.every = world, fm, ap, every
        self.columns: dict[str, list] = {c: [] for c in TRAJECTORY_COLUMNS}
        self._ticks = 0

    def __call__(self, s: AircraftState, c: Controls) -> None:
        self._ticks += 1
        if (self._ticks - 1) % self.every:
            return
        ap = self.ap
        rwy = self.world.geodetic_to_runway(s.lat_deg, s.lon_deg, s.alt_msl_m)
        wind = self.fm.total_wind_ned_m_s()
        dev = ap.glide.deviation_deg(ap.e, ap.n, s.alt_msl_m) if ap.glide and ap.phase is Phase.FINAL else math.nan
        row = (
            s.time_s, ap.phase.value, s.lat_deg, s.lon_deg, s.alt_msl_m, rwy[0], rwy[1], rwy[2],
            s.airspeed_m_s, s.groundspeed_m_s, -s.vel_down_m_s, math.degrees(s.roll_rad),
            math.degrees(s.pitch_rad), math.degrees(s.yaw_rad) % 360.0,
            c.elevator, c.aileron, c.rudder, c.throttle, c.speedbrake, c.flap, c.brake,
            wind[0], wind[1], wind[2], dev,
        )
        for name, value in zip(TRAJECTORY_COLUMNS, row, strict=True):
            self.columns[name].append(value if isinstance(value, str) else float(value))


class _GustHook:
    """Starts each scheduled gust in the flight model at its time."""

    def __init__(self, fm: FlightModel, gusts: list[Gust]) -> None:
        self.fm = fm
        self.pending = list(gusts)

    def __call__(self, s: AircraftState, c: Controls) -> None:
        while self.pending and s.time_s >= self.pending[0].time_s:
            g = self.pending.pop(0)
            self.fm.start_gust(g.north_m_s, g.east_m_s, g.rise_s, g.hold_s, g.decay_s)


class _StopHook:
    def __init__(self, requested: Callable[[], str | None]) -> None:
        self.requested = requested

    def __call__(self, s: AircraftState, c: Controls) -> None:
        why = self.requested()
        if why:
            raise Stop("stopped", f"{why} received at {s.time_s:.1f} s; the run so far is kept")


def _fault_hook(seed: int) -> Callable[[AircraftState, Controls], None] | None:
    """``$RUNWAY_SITL_FAULT`` makes the rig fail on purpose, so tests (and users checking their CI)
    can see a failure of the rig exit 3, not 1, and a sweep survive a dead worker:
    ``sim:T`` raises an internal error at simulated time T; ``exit:T`` ends the process at once
    there, as a crash in a native library would. ``,seed=N`` limits it to runs with that seed."""
    spec = os.environ.get(FAULT_ENV, "")
    kind, _, rest = spec.partition(":")
    if kind not in ("sim", "exit"):
        return None
    when, _, cond = rest.partition(",")
    try:
        at_s = float(when)
    except ValueError:
        at_s = 0.0
    if cond.startswith("seed=") and cond[5:].strip() != str(seed):
        return None

    def hook(s: AircraftState, c: Controls) -> None:
        if s.time_s >= at_s:
            if kind == "exit":
                os._exit(70)
            raise InjectedFault(f"fault injected by ${FAULT_ENV}={spec} at {s.time_s:.2f} s")

    return hook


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
