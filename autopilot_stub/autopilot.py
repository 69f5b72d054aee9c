"""The flight controller: mission executor and flight-phase machine over the guidance laws and
control loops. ``tick(state) -> Controls`` at a fixed rate; commands (go-around) may arrive at
any time between ticks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot_stub import guidance as gd
from autopilot_stub import mission as ms
from autopilot_stub.control import Loops, clamp
from autopilot_stub.geo import EnuFrame, wrap_pi
from autopilot_stub.guidance import GlidePath, L1Params, Phase
from autopilot_stub.state import AircraftState, Controls


@dataclass(frozen=True)
class AutopilotParams:
    """The stub's tunables (later exposed as MAVLink parameters)."""

    approach_speed_m_s: float = 22.0
    cruise_speed_m_s: float = 28.0
    min_speed_m_s: float = 18.0  # 1.15 x clean stall: underspeed protection starts here
    glideslope_deg: float = 6.0
    flare_height_m: float | None = None  # None: from the sink rate on the glide path
    flare_tau_s: float = 2.0
    touchdown_sink_m_s: float = 0.4
    decision_height_m: float = 30.0
    missed_approach_height_m: float = 120.0
    land_flap: float = 1.0
    takeoff_flap: float = 0.3
    rotate_speed_m_s: float = 19.0
    takeoff_pitch_deg: float = 8.0
    climb_rate_max_m_s: float = 4.0
    sink_rate_max_m_s: float = 6.0
    bank_limit_deg: float = 30.0
    final_bank_limit_deg: float = 15.0
    flare_bank_limit_deg: float = 8.0
    decrab_height_m: float = 6.0
    final_l1_period_s: float = 14.0
    final_l1_damping: float = 1.0  # critically damped: no S-turns after joining a short final
    waypoint_radius_m: float = 40.0
    loiter_radius_m: float = ms.WP_LOITER_RAD_DEFAULT_M  # WP_LOITER_RAD; the bank limit may widen it
    rtl_altitude_m: float = ms.RTL_ALTITUDE_DEFAULT_M  # above home
    # RTL_AUTOLAND: 0 loiter at home, 1 fly home then the landing sequence after the DO_LAND_START
    # nearest the aircraft, 2 go to that landing sequence at once. ArduPlane's default is 0; this
    # rig exists to land, so a mission that asks for RTL with a landing sequence lands.
    rtl_autoland: int = 1
    glide_path_from_mission: bool = False  # the leg into NAV_LAND sets the glideslope (ArduPlane)
    min_glideslope_deg: float = 2.5
    max_glideslope_deg: float = 12.0
    loiter_alt_tolerance_m: float = 5.0  # LOITER_TO_ALT: "reached" within this
    # Stabilised-approach gates (airline practice, scaled to a small UAV): at each height and at
    # the decision height, or go around naming what failed.
    stabilised_gates: bool = True
    gate_heights_m: tuple[float, ...] = (100.0,)
    gate_lateral_m: float = 5.0  # lateral limit: this plus gate_lateral_deg seen from the aim point
    gate_lateral_deg: float = 2.0
    gate_vertical_deg: float = 1.0
    gate_bank_deg: float = 20.0
    gate_speed_low_m_s: float = 4.0
    gate_speed_high_m_s: float = 8.0
    gate_sink_extra_m_s: float = 2.5
    brake: float = 0.6


TAKEOFF_MIN_HEIGHT_M = 10.0  # a takeoff is never complete below this height above the ground


@dataclass
class Event:
    time_s: float
    kind: str  # "phase", "command", "mission"
    text: str


@dataclass
class _Nav:
    e: float
    n: float
    alt_msl_m: float
    above_terrain_m: float | None = None  # terrain frames: the target follows the terrain below


TerrainModel = Callable[[float, float], float]  # (lat_deg, lon_deg) -> terrain elevation, m MSL


@dataclass
class _LoiterState:
    entered: bool = False
    start_time_s: float = 0.0
    angle_rad: float = 0.0
    last_bearing: float | None = None


@dataclass
class Autopilot:
    mission: ms.Mission
    params: AutopilotParams = field(default_factory=AutopilotParams)
    rate_hz: float = 50.0
    # The terrain the TERRAIN_ALT frames and the landing refer to. None: flat at home's elevation.
    terrain_msl_m: TerrainModel | None = None

    def __post_init__(self) -> None:
        self._load(self.mission)
        self.loops = Loops()
        self.dt = 1.0 / self.rate_hz
        self.phase = Phase.CRUISE
        self.current = 1
        self.prev: _Nav = self.nav[0]  # type: ignore[assignment]
        self.landing_sequence = False
        self.speed_override_m_s: float | None = None
        self.jumps_done: dict[int, int] = {}
        self.loiter = _LoiterState()
        self.glide: GlidePath | None = None
        self.final_established = False
        self._gate_last_height_m: float | None = None
        self.land_course_rad = 0.0
        self.capture_time_s: float | None = None
        self.flare_height_m: float | None = None
        self.flare_tau_s = self.params.flare_tau_s
        self.ground_time_s: float | None = None
        self.takeoff_course_rad: float | None = None
        self.takeoff_line: tuple[tuple[float, float], tuple[float, float]] | None = None
        self.hold: _Nav | None = None
        self.events: list[Event] = []
        self.time_s = 0.0
        self.e = self.n = 0.0
        self.lat_deg, self.lon_deg = self.mission.home.lat_deg, self.mission.home.lon_deg
        self.rtl_loitering = False
        self._last_alt_msl_m = self.home_alt_msl_m

    def terrain_at(self, lat_deg: float, lon_deg: float) -> float:
        """Terrain elevation (m MSL) under a point: the terrain model's, else flat at home."""
        if self.terrain_msl_m is None:
            return self.home_alt_msl_m
        return float(self.terrain_msl_m(lat_deg, lon_deg))

    def _load(self, mission: ms.Mission) -> None:
        self.mission = mission
        home = mission.home
        self.home_alt_msl_m = home.alt_m
        self.frame = EnuFrame(home.lat_deg, home.lon_deg, home.alt_m)
        self.nav: list[_Nav | None] = []
        for it in mission.items:
            if it.command == ms.NAV_RETURN_TO_LAUNCH:
                self.nav.append(_Nav(0.0, 0.0, self.home_alt_msl_m + self.params.rtl_altitude_m))
            elif it.is_nav or it.seq == 0:
                e, n, _ = self.frame.to_enu(it.lat_deg, it.lon_deg, 0.0)
                terrain = self.terrain_at(it.lat_deg, it.lon_deg)
                self.nav.append(_Nav(float(e), float(n), it.alt_msl_m(self.home_alt_msl_m, terrain),
                                     it.alt_m if it.terrain_relative else None))
            else:
                self.nav.append(None)

    def _target_alt(self, nav: _Nav) -> float:
        """A nav point's altitude target now: terrain frames ride on the terrain under the aircraft."""
        if nav.above_terrain_m is None:
            return nav.alt_msl_m
        return self.terrain_at(self.lat_deg, self.lon_deg) + nav.above_terrain_m

    # Mission and mode changes from the ground station ----------------------------------------
    def set_mission(self, mission: ms.Mission) -> None:
        """Replace the mission (an upload). Flying on: the current item keeps its index where it
        still exists, as ArduPilot does."""
        ms.validate(mission)
        self._load(mission)
        self.current = min(self.current, len(mission) - 1)
        self.glide = None
        self.final_established = False
        self._gate_last_height_m = None
        if not self.mission.items[self.current].is_nav:
            # The kept index is a DO item in the new mission: run on to its next NAV item (or the
            # end), as at any other arrival at a DO item; flying to a DO item has no target.
            self._run_do_commands()

    def set_current(self, index: int, time_s: float) -> bool:
        """Jump to a mission item (MISSION_SET_CURRENT, MISSION_START, DO_LAND_START)."""
        if not 1 <= index < len(self.mission) or self.phase in (Phase.ROLLOUT, Phase.LANDED):
            return False
        self.hold = None
        self.current = index
        self.glide = None
        self.final_established = False
        self._gate_last_height_m = None
        self.loiter = _LoiterState()
        self._log(time_s, "mission", f"current item set to {index}")
        self._run_do_commands()
        self._set_phase(self._phase_for_item(), time_s)
        return True

    def hold_here(self, s: AircraftState) -> bool:
        """LOITER mode: circle the present position at the present altitude."""
        if self.phase in (Phase.ROLLOUT, Phase.LANDED, Phase.TAKEOFF):
            return False
        self.hold = self._here(s)
        self.landing_sequence = False
        self._set_phase(Phase.LOITER, s.time_s)
        return True

    def resume(self, time_s: float) -> bool:
        """AUTO mode: fly the mission from the current item."""
        if self.hold is None:
            return True
        return self.set_current(max(self.current, 1), time_s)

    @property
    def mode(self) -> str:
        return "LOITER" if self.hold is not None and self.phase is Phase.LOITER else "AUTO"

    # Engagement and commands -----------------------------------------------------------------
    def engage(self, s: AircraftState, current_index: int, controls: Controls) -> None:
        """Start flying the mission at ``current_index`` from the present state, bumpless."""
        self.time_s = s.time_s
        self.current = current_index
        prev = self._previous_nav(current_index)
        self.prev = prev if prev is not None else self._here(s)
        thrust = controls.throttle if controls.throttle > 0 else -controls.speedbrake
        climb = -s.vel_down_m_s
        self.loops.engage(controls.elevator, s.pitch_rad, climb / max(s.airspeed_m_s, 10.0), thrust)
        self._run_do_commands()
        self._set_phase(self._phase_for_item(), s.time_s)

    def command_go_around(self, time_s: float) -> tuple[bool, str]:
        """MAV_CMD_DO_GO_AROUND: accepted while landing and still airborne."""
        if self.phase in gd.AIRBORNE_LANDING_PHASES:
            self._log(time_s, "command", "go-around commanded")
            self._begin_go_around(time_s)
            return True, "accepted"
        return False, f"not landing (phase {self.phase.value})"

    # The tick --------------------------------------------------------------------------------
    def tick(self, s: AircraftState) -> Controls:
        self.time_s = s.time_s
        self.lat_deg, self.lon_deg = s.lat_deg, s.lon_deg
        self._last_alt_msl_m = s.alt_msl_m
        e, n, _ = self.frame.to_enu(s.lat_deg, s.lon_deg, 0.0)
        self.e, self.n = float(e), float(n)
        p = self.phase
        if p is Phase.TAKEOFF:
            return self._takeoff(s)
        if p in (Phase.ROLLOUT, Phase.LANDED):
            return self._rollout(s)
        if p is Phase.GO_AROUND:
            return self._go_around(s)
        if self.hold is not None:
            return self._loiter(s, self.hold, self.params.loiter_radius_m, self.params.loiter_radius_m >= 0)
        item = self.mission.items[self.current] if self.current < len(self.mission) else None
        if item is None:
            last = self.prev
            return self._loiter(s, last, self.params.loiter_radius_m, self.params.loiter_radius_m >= 0)
        if item.command == ms.NAV_LAND:
            return self._land(s, item)
        if item.is_loiter:
            return self._loiter_item(s, item, item.loiter_radius_m(self.params.loiter_radius_m))
        if item.command == ms.NAV_RETURN_TO_LAUNCH:
            return self._rtl(s)
        if item.command == ms.NAV_TAKEOFF:  # already airborne: treat as a climb to its altitude
            alt = item.alt_msl_m(self.home_alt_msl_m, self.terrain_at(s.lat_deg, s.lon_deg))
            return self._waypoint(s, self.prev, _Nav(self.e, self.n, alt))
        return self._waypoint(s, self.prev, self.nav[self.current])  # type: ignore[arg-type]

    # Mission sequencing -----------------------------------------------------------------------
    def _previous_nav(self, index: int) -> _Nav | None:
        for i in range(index - 1, -1, -1):
            if self.nav[i] is not None and (i == 0 or self.mission.items[i].is_nav):
                return self.nav[i]
        return None

    @property
    def _alt_now(self) -> float:
        return self._last_alt_msl_m

    def _here(self, s: AircraftState) -> _Nav:
        e, n, _ = self.frame.to_enu(s.lat_deg, s.lon_deg, 0.0)
        return _Nav(float(e), float(n), s.alt_msl_m)

    def _run_do_commands(self) -> None:
        """Execute DO items at the current index until a NAV item is current."""
        guard = 0
        while self.current < len(self.mission) and not self.mission.items[self.current].is_nav:
            item = self.mission.items[self.current]
            guard += 1
            if guard > 1000:
                raise ms.MissionError(self.current, "DO_JUMP loop without a NAV item")
            if item.command == ms.DO_LAND_START:
                self.landing_sequence = True
                self._log(self.time_s, "mission", f"landing sequence started at item {self.current}")
            elif item.command == ms.DO_CHANGE_SPEED and item.param2 > 0:
                self.speed_override_m_s = item.param2
            elif item.command == ms.DO_JUMP:
                target, repeat = int(item.param1), int(item.param2)
                done = self.jumps_done.get(self.current, 0)
                if repeat < 0 or done < repeat:
                    self.jumps_done[self.current] = done + 1
                    self.current = target
                    continue
            self.current += 1

    def _advance(self, s: AircraftState, here: bool = False) -> None:
        """The current item is done; ``here``: the next leg starts from the aircraft's position
        (items without a position of their own, such as a takeoff at 0, 0)."""
        nav = self.nav[self.current]
        item = self.mission.items[self.current] if self.current < len(self.mission) else None
        if here or (item is not None and item.command == ms.NAV_TAKEOFF and not item.has_position):
            self.prev = self._here(s)
        elif nav is not None:
            self.prev = nav
        self.rtl_loitering = False
        self._log(s.time_s, "mission", f"item {self.current} done")
        self.current += 1
        self.loiter = _LoiterState()
        self._run_do_commands()
        self._set_phase(self._phase_for_item(), s.time_s)

    def _phase_for_item(self) -> Phase:
        if self.current >= len(self.mission):
            return Phase.LOITER
        cmd = self.mission.items[self.current].command
        if cmd == ms.NAV_LAND:
            return Phase.APPROACH
        if cmd == ms.NAV_TAKEOFF and self.phase is Phase.TAKEOFF:
            return Phase.TAKEOFF
        if cmd in ms.LOITER_COMMANDS:
            return Phase.LOITER
        return Phase.APPROACH if self.landing_sequence else Phase.CRUISE

    def _set_phase(self, phase: Phase, time_s: float) -> None:
        if phase is not self.phase:
            self._log(time_s, "phase", f"{self.phase.value} -> {phase.value}")
            self.phase = phase

    def _log(self, time_s: float, kind: str, text: str) -> None:
        self.events.append(Event(round(time_s, 4), kind, text))

    def begin_takeoff(self, s: AircraftState) -> None:
        """On the ground at the start of a mission whose first NAV item is NAV_TAKEOFF."""
        self.phase = Phase.TAKEOFF
        self.takeoff_course_rad = s.yaw_rad
        e, n, _ = self.frame.to_enu(s.lat_deg, s.lon_deg, 0.0)
        ahead = (float(e) + 1000 * math.sin(s.yaw_rad), float(n) + 1000 * math.cos(s.yaw_rad))
        self.takeoff_line = ((float(e), float(n)), ahead)
        self._log(s.time_s, "phase", "takeoff")

    # Phase behaviours ------------------------------------------------------------------------
    def _speed_target(self) -> float:
        if self.landing_sequence:
            return self.params.approach_speed_m_s
        return self.speed_override_m_s or self.params.cruise_speed_m_s

    def _flap(self) -> float:
        return self.params.land_flap if self.landing_sequence else 0.0

    def _fly(
        self,
        s: AircraftState,
        accel_m_s2: float,
        bank_limit_deg: float,
        climb_cmd_m_s: float,
        speed_cmd_m_s: float,
        flap: float,
        thrust_override: float | None = None,
        heading_hold_rad: float | None = None,
        pitch_limits_deg: tuple[float, float] = (-20.0, 20.0),
    ) -> Controls:
        """The shared airborne path: lateral acceleration and climb rate -> surfaces."""
        p = self.params
        dt = self.dt
        # Underspeed protection: never trade airspeed below the minimum for climb.
        # 2 m/s of climb per m/s of margin: full climb rate at 3 m/s above, level at 1 m/s above.
        climb_cmd_m_s = min(climb_cmd_m_s, 2.0 * (s.airspeed_m_s - p.min_speed_m_s - 1.0))
        v = max(s.airspeed_m_s, 10.0)
        ff_pitch = math.asin(clamp(climb_cmd_m_s / v, -0.5, 0.5))
        pitch_cmd = clamp(
            self.loops.pitch_for_climb(s, climb_cmd_m_s, ff_pitch, dt),
            math.radians(pitch_limits_deg[0]),
            math.radians(pitch_limits_deg[1]),
        )
        elevator = self.loops.elevator_for_pitch(s, pitch_cmd, dt)
        if thrust_override is None:
            thrust = self.loops.thrust_for_speed(s, speed_cmd_m_s, 0.0, dt)
        else:
            thrust = thrust_override
            self.loops.speed.integral = thrust_override
        bank_cmd = gd.bank_for_accel(accel_m_s2, math.radians(bank_limit_deg))
        aileron = self.loops.aileron_for_bank(s, bank_cmd, dt)
        if heading_hold_rad is None:
            rudder = self.loops.rudder_coordinated(s)
        else:
            rudder = self.loops.rudder_for_heading(s, wrap_pi(heading_hold_rad - s.yaw_rad))
        return Controls(
            elevator=elevator,
            aileron=aileron,
            rudder=rudder,
            throttle=max(thrust, 0.0),
            flap=flap,
            speedbrake=max(-thrust, 0.0),
        )

    def _vel(self, s: AircraftState) -> tuple[float, float]:
        return (s.vel_east_m_s, s.vel_north_m_s)

    def _climb_to(self, s: AircraftState, alt_target_m: float, ff_m_s: float = 0.0) -> float:
        p = self.params
        cmd = ff_m_s + self.loops.g.alt_kp * (alt_target_m - s.alt_msl_m)
        return clamp(cmd, -p.sink_rate_max_m_s, p.climb_rate_max_m_s)

    def _waypoint(self, s: AircraftState, a: _Nav, b: _Nav) -> Controls:
        p = self.params
        pos = (self.e, self.n)
        leg = math.hypot(b.e - a.e, b.n - a.n)
        along = ((self.e - a.e) * (b.e - a.e) + (self.n - a.n) * (b.n - a.n)) / leg if leg > 1 else leg
        dist = math.hypot(b.e - self.e, b.n - self.n)
        if dist < max(p.waypoint_radius_m, self._turn_lead_m(s, a, b)) or along >= leg:
            self._advance(s)
            return self.tick(s) if self.phase is not Phase.LANDED else self._rollout(s)
        if leg > 1:
            accel, _ = gd.l1_line(pos, self._vel(s), (a.e, a.n), (b.e, b.n), L1Params())
        else:
            accel = 0.0
        frac = clamp(along / leg, 0.0, 1.0) if leg > 1 else 1.0
        alt_a, alt_b = self._target_alt(a), self._target_alt(b)
        alt_target = alt_a + (alt_b - alt_a) * frac
        climb = self._climb_to(s, alt_target)
        return self._fly(s, accel, p.bank_limit_deg, climb, self._speed_target(), self._flap())

    def _next_nav(self, index: int) -> _Nav | None:
        """The NAV point after item ``index`` in mission order (DO items skipped)."""
        for i in range(index + 1, len(self.mission)):
            if self.mission.items[i].is_nav and self.nav[i] is not None:
                return self.nav[i]
        return None

    def _turn_lead_m(self, s: AircraftState, a: _Nav, b: _Nav) -> float:
        """Turn anticipation: start the turn onto the next leg where a turn at the bank limit's
        radius meets it tangentially, R tan(turn / 2), so a short final is joined, not overshot.
        The radius is from the ground speed (the wind is in it) at 80 % of the bank limit, leaving
        the lateral guidance room to correct."""
        c = self._next_nav(self.current)
        item = self.mission.items[self.current]
        nxt = next((self.mission.items[i] for i in range(self.current + 1, len(self.mission))
                    if self.mission.items[i].is_nav), None)
        if c is None or nxt is None or nxt.is_loiter or item.is_loiter:
            return 0.0
        out_len = math.hypot(c.e - b.e, c.n - b.n)
        if out_len < 1.0:
            return 0.0
        turn = abs(wrap_pi(math.atan2(c.e - b.e, c.n - b.n) - math.atan2(b.e - a.e, b.n - a.n)))
        vg = max(s.groundspeed_m_s, 10.0)
        radius = vg * vg / (gd.G * math.tan(math.radians(0.8 * self.params.bank_limit_deg)))
        roll_in_s = 1.0  # the time to roll into the turn, flown straight on
        lead = radius * math.tan(min(turn, math.radians(150.0)) / 2.0) + vg * roll_in_s * min(turn / 0.5, 1.0)
        return min(lead, 0.5 * out_len)

    def loiter_radius_flown_m(self, radius_m: float, speed_m_s: float) -> float:
        """The radius actually flown: the asked one, widened to what the bank limit allows at this
        speed (ArduPlane limits WP_LOITER_RAD by the roll limit the same way)."""
        tan_bank = math.tan(math.radians(self.params.bank_limit_deg))
        return max(abs(radius_m), speed_m_s * speed_m_s / (gd.G * tan_bank) * 1.1)

    def _heading_to_next_ok(self, s: AircraftState) -> bool:
        """Heading-required loiter exits: the ground track points at the next NAV item (10 deg)."""
        nxt = next((self.nav[i] for i in range(self.current + 1, len(self.mission))
                    if self.mission.items[i].is_nav and self.nav[i] is not None), None)
        if nxt is None or s.groundspeed_m_s < 1.0:
            return True
        bearing = math.atan2(nxt.e - self.e, nxt.n - self.n)
        track = math.atan2(s.vel_east_m_s, s.vel_north_m_s)
        return abs(wrap_pi(bearing - track)) < math.radians(10.0)

    def _loiter_item(self, s: AircraftState, item: ms.MissionItem, radius: float) -> Controls:
        """LOITER_UNLIM / TURNS / TIME / TO_ALT as ArduPlane flies them: the time and the turns
        count from the moment the aircraft is on the circle."""
        centre = self.nav[self.current]
        assert centre is not None
        st = self.loiter
        radius = self.loiter_radius_flown_m(radius, self._speed_target())
        rx, ry = self.e - centre.e, self.n - centre.n
        dist = math.hypot(rx, ry)
        if not st.entered and abs(dist - radius) < max(0.25 * radius, 15.0):
            st.entered, st.start_time_s = True, s.time_s
            self._log(s.time_s, "mission", f"item {self.current}: on the loiter circle ({radius:.0f} m)")
        if st.entered:
            bearing = math.atan2(rx, ry)
            if st.last_bearing is not None:
                st.angle_rad += abs(wrap_pi(bearing - st.last_bearing))
            st.last_bearing = bearing
            cmd = item.command
            if cmd == ms.NAV_LOITER_TIME:
                done = s.time_s - st.start_time_s >= item.param1
            elif cmd == ms.NAV_LOITER_TURNS:
                done = st.angle_rad >= 2 * math.pi * item.param1
            elif cmd == ms.NAV_LOITER_TO_ALT:
                done = abs(s.alt_msl_m - self._target_alt(centre)) <= self.params.loiter_alt_tolerance_m
            else:
                done = False  # LOITER_UNLIM: until told otherwise
            if done and item.loiter_heading_required():
                done = self._heading_to_next_ok(s)
            if done:
                self._advance(s)
                return self.tick(s)
        return self._loiter(s, centre, radius, item.loiter_clockwise())

    def _loiter(self, s: AircraftState, centre: _Nav, radius: float, clockwise: bool) -> Controls:
        radius = self.loiter_radius_flown_m(radius, self._speed_target())
        accel, _ = gd.l1_loiter((self.e, self.n), self._vel(s), (centre.e, centre.n), radius, clockwise, L1Params())
        climb = self._climb_to(s, self._target_alt(centre))
        return self._fly(s, accel, self.params.bank_limit_deg, climb, self._speed_target(), self._flap())

    # Return to launch --------------------------------------------------------------------------
    def nearest_landing_start(self) -> int | None:
        """The DO_LAND_START to use: the nearest one to the aircraft, in all three dimensions, by
        its own position when it has one, else by the first NAV item after it (ArduPlane)."""
        best, best_d = None, math.inf
        for i in self.mission.indices_of(ms.DO_LAND_START):
            it = self.mission.items[i]
            if it.has_position:
                e, n, _ = self.frame.to_enu(it.lat_deg, it.lon_deg, 0.0)
                alt = it.alt_msl_m(self.home_alt_msl_m)
            else:
                nav = next((self.nav[j] for j in range(i + 1, len(self.mission))
                            if self.mission.items[j].is_nav and self.nav[j] is not None), None)
                if nav is None:
                    continue
                e, n, alt = nav.e, nav.n, nav.alt_msl_m
            d = math.dist((float(e), float(n), alt), (self.e, self.n, self._alt_now))
            if d < best_d:
                best, best_d = i, d
        return best

    def _jump_to_landing(self, s: AircraftState) -> Controls | None:
        start = self.nearest_landing_start()
        if start is None:
            return None
        self._log(s.time_s, "mission", f"RTL autoland: landing sequence from item {start}")
        self.prev = self._here(s)
        self.rtl_loitering = False
        self.set_current(start, s.time_s)
        return self.tick(s)

    def _rtl(self, s: AircraftState) -> Controls:
        """NAV_RETURN_TO_LAUNCH: home at the RTL altitude (climbing at once if below it, else
        descending in proportion to the distance), circle it; with RTL_AUTOLAND the landing
        sequence follows (2: at once, 1: once circling home)."""
        p = self.params
        if p.rtl_autoland == 2:
            out = self._jump_to_landing(s)
            if out is not None:
                return out
        home = self.nav[self.current]
        assert home is not None
        radius = self.loiter_radius_flown_m(p.loiter_radius_m, self._speed_target())
        dist = math.hypot(self.e - home.e, self.n - home.n)
        if not self.rtl_loitering and dist <= radius * 1.25:
            self.rtl_loitering = True
            self._log(s.time_s, "mission", "RTL: circling home")
        if self.rtl_loitering:
            if p.rtl_autoland == 1:
                out = self._jump_to_landing(s)
                if out is not None:
                    return out
            return self._loiter(s, home, p.loiter_radius_m, p.loiter_radius_m >= 0)
        a = self.prev
        leg = max(math.hypot(home.e - a.e, home.n - a.n), 1.0)
        accel, _ = gd.l1_line((self.e, self.n), self._vel(s), (a.e, a.n), (home.e, home.n), L1Params())
        start_alt = a.alt_msl_m
        if start_alt <= home.alt_msl_m:
            alt_target = home.alt_msl_m
        else:
            alt_target = home.alt_msl_m + (start_alt - home.alt_msl_m) * clamp(dist / leg, 0.0, 1.0)
        climb = self._climb_to(s, alt_target)
        return self._fly(s, accel, p.bank_limit_deg, climb, self._speed_target(), self._flap())

    # Landing ---------------------------------------------------------------------------------
    def _land(self, s: AircraftState, item: ms.MissionItem) -> Controls:
        p = self.params
        land = self.nav[self.current]
        assert land is not None
        a = self.prev
        if math.hypot(land.e - a.e, land.n - a.n) < 1.0:
            a = self.nav[0]  # type: ignore[assignment]
        course = math.atan2(land.e - a.e, land.n - a.n)
        if self.glide is None:
            self.land_course_rad = course
            self.glide = self._glide_path(s, item, land, a, course)
            self.landing_sequence = True
        glide = self.glide
        far = (land.e + 5000 * math.sin(course), land.n + 5000 * math.cos(course))
        final_l1 = L1Params(period_s=p.final_l1_period_s, damping=p.final_l1_damping)
        accel, cross = gd.l1_line((self.e, self.n), self._vel(s), (a.e, a.n), far, final_l1)
        track = math.atan2(s.vel_east_m_s, s.vel_north_m_s)
        if not self.final_established and abs(wrap_pi(track - course)) < math.radians(15.0) and abs(cross) < 15.0:
            self.final_established = True
            self._log(s.time_s, "mission", f"established on the final course ({cross:+.1f} m)")
        # The turn onto final may use the full bank limit; once established, the final's limit holds.
        turn_bank = p.final_bank_limit_deg if self.final_established else p.bank_limit_deg
        vg_along = s.vel_east_m_s * math.sin(course) + s.vel_north_m_s * math.cos(course)
        glide_alt = glide.target_alt_msl_m(self.e, self.n)
        tan_gs = math.tan(glide.glideslope_rad)
        failed = self._stabilised_gates(s, cross, vg_along * tan_gs)
        if failed is not None:
            self._log(s.time_s, "command", f"go-around: unstable approach, {failed}")
            self._begin_go_around(s.time_s)
            return self._go_around(s)

        if self.phase is Phase.APPROACH:
            if s.alt_msl_m >= glide_alt - 2.0:
                self.capture_time_s = s.time_s
                self._set_phase(Phase.FINAL, s.time_s)
            else:
                climb = self._climb_to(s, min(a.alt_msl_m, glide_alt))
                return self._fly(s, accel, turn_bank, climb, p.approach_speed_m_s, p.land_flap)

        if self.phase is Phase.FINAL:
            sink_nominal = max(vg_along, 5.0) * tan_gs
            flare_h = p.flare_height_m or gd.auto_flare_height_m(sink_nominal, p.flare_tau_s)
            if s.height_agl_m <= flare_h:
                self.flare_height_m = flare_h
                sink_now = max(s.vel_down_m_s, p.touchdown_sink_m_s + 0.2)
                self.flare_tau_s = max(flare_h / (sink_now - p.touchdown_sink_m_s), 0.6)
                self._set_phase(Phase.FLARE, s.time_s)
            else:
                climb = self._climb_to(s, glide_alt, -max(vg_along, 0.0) * tan_gs)
                bank = turn_bank if s.height_agl_m > 15 else p.flare_bank_limit_deg
                return self._fly(s, accel, bank, climb, p.approach_speed_m_s, p.land_flap)

        if s.on_ground:
            self.ground_time_s = s.time_s
            self._set_phase(Phase.ROLLOUT, s.time_s)
            return self._rollout(s)
        # FLARE
        sink = gd.flare_sink_target(s.height_agl_m, self.flare_tau_s, p.touchdown_sink_m_s)
        heading = course if s.height_agl_m < p.decrab_height_m else None
        return self._fly(
            s, accel, p.flare_bank_limit_deg, -sink, p.approach_speed_m_s * 0.95, p.land_flap,
            heading_hold_rad=heading, pitch_limits_deg=(-6.0, 12.0),
        )

    def _stabilised_gates(self, s: AircraftState, cross_m: float, sink_nominal_m_s: float) -> str | None:
        """Stabilised-approach gates: crossing each gate height on the way down, the approach must
        be established on the final course and the glide path, wings nearly level, on speed and
        not sinking fast. Returns the failed gate and check (None: stable, or no gate crossed).
        Gates above the height the landing leg began at are not judged (a short circuit final)."""
        p = self.params
        if not p.stabilised_gates or self.phase not in (Phase.APPROACH, Phase.FINAL) or self.glide is None:
            return None
        h = s.height_agl_m
        last = self._gate_last_height_m
        self._gate_last_height_m = h if last is None else min(last, h)
        if last is None:
            return None
        for gate in sorted({*p.gate_heights_m, p.decision_height_m}, reverse=True):
            if not last > gate >= h:
                continue
            dev = self.glide.deviation_deg(self.e, self.n, s.alt_msl_m)
            # Like a localiser: an angle seen from the aim point, plus a floor for the last metres.
            to_aim = max(self.glide.distance_to_aim_m(self.e, self.n), 0.0)
            lateral_limit = p.gate_lateral_m + to_aim * math.tan(math.radians(p.gate_lateral_deg))
            sink = s.vel_down_m_s
            checks = (
                ("lateral", self.final_established and abs(cross_m) <= lateral_limit,
                 f"{cross_m:+.1f} m off the final course (limit {lateral_limit:.0f} m)"
                 if self.final_established else "not established on the final course"),
                ("vertical", self.phase is Phase.FINAL and abs(dev) <= p.gate_vertical_deg,
                 f"{dev:+.2f} deg off the glide path (limit {p.gate_vertical_deg:g})"
                 if self.phase is Phase.FINAL else "glide path not captured"),
                ("bank", abs(math.degrees(s.roll_rad)) <= p.gate_bank_deg,
                 f"bank {math.degrees(s.roll_rad):+.1f} deg (limit {p.gate_bank_deg:g})"),
                ("airspeed", -p.gate_speed_low_m_s <= s.airspeed_m_s - p.approach_speed_m_s <= p.gate_speed_high_m_s,
                 f"airspeed {s.airspeed_m_s:.1f} m/s (approach {p.approach_speed_m_s:g}, "
                 f"-{p.gate_speed_low_m_s:g}/+{p.gate_speed_high_m_s:g})"),
                ("sink", sink <= sink_nominal_m_s + p.gate_sink_extra_m_s,
                 f"sink {sink:.1f} m/s (nominal {sink_nominal_m_s:.1f} + {p.gate_sink_extra_m_s:g})"),
            )
            bad = [f"{name}: {text}" for name, ok, text in checks if not ok]
            self._log(s.time_s, "mission", f"{gate:g} m gate: " + ("; ".join(bad) if bad else "stable ("
                      + "; ".join(text for _, _, text in checks) + ")"))
            if bad:
                return f"{gate:g} m gate failed - " + "; ".join(bad)
        return None

    def _glide_path(self, s: AircraftState, item: ms.MissionItem, land: _Nav, a: _Nav, course: float) -> GlidePath:
        """The glide path to the NAV_LAND point, aimed at the ground there (the terrain model, as
        ArduPlane's rangefinder-corrected landing does); its slope from the scenario, or with
        ``glide_path_from_mission`` from the leg into the NAV_LAND (as ArduPlane flies it)."""
        p = self.params
        ground = self.terrain_at(item.lat_deg, item.lon_deg)
        if abs(land.alt_msl_m - ground) > 1.0:
            self._log(s.time_s, "mission", f"NAV_LAND altitude {land.alt_msl_m:.1f} m MSL is "
                      f"{land.alt_msl_m - ground:+.1f} m off the ground there: aiming at the ground")
        slope_deg = p.glideslope_deg
        if p.glide_path_from_mission:
            run = math.hypot(land.e - a.e, land.n - a.n)
            mission_deg = math.degrees(math.atan2(a.alt_msl_m - ground, run)) if run > 1.0 else math.nan
            if p.min_glideslope_deg <= mission_deg <= p.max_glideslope_deg:
                slope_deg = mission_deg
                self._log(s.time_s, "mission", f"glide path from the mission: {mission_deg:.2f} deg")
            else:
                self._log(s.time_s, "mission", f"the mission's final leg descends at {mission_deg:.2f} deg, outside "
                          f"{p.min_glideslope_deg:g}..{p.max_glideslope_deg:g}: flying {slope_deg:g} deg")
        return GlidePath(land.e, land.n, ground, course, math.radians(slope_deg))

    def _rollout(self, s: AircraftState) -> Controls:
        p = self.params
        course = self.land_course_rad
        a = self.glide
        cross = 0.0
        if a is not None:
            cross = (self.e - a.aim_e_m) * math.cos(course) - (self.n - a.aim_n_m) * math.sin(course)
        heading_err = wrap_pi(course - s.yaw_rad)
        on_ground_for = s.time_s - (self.ground_time_s if self.ground_time_s is not None else s.time_s)
        if self.phase is Phase.ROLLOUT and s.groundspeed_m_s < 1.0:
            self._set_phase(Phase.LANDED, s.time_s)
        elevator = self.loops.elevator_for_pitch(s, math.radians(-1.0), self.dt)
        return Controls(
            elevator=elevator,
            aileron=self.loops.aileron_for_bank(s, 0.0, self.dt),
            rudder=clamp(self.loops.g.heading_k * heading_err - 0.03 * cross, -1, 1),
            throttle=0.0,
            flap=p.land_flap,
            speedbrake=1.0,
            # Full brakes once slow: a light aircraft rolling slowly in a crosswind weathervanes.
            brake=(0.0 if on_ground_for <= 1.0 else p.brake if s.groundspeed_m_s > 6.0 else 1.0)
            if self.phase is Phase.ROLLOUT else 1.0,
            steering=self.loops.steering(cross, heading_err),
        )

    # Go-around and takeoff --------------------------------------------------------------------
    def _begin_go_around(self, time_s: float) -> None:
        self._set_phase(Phase.GO_AROUND, time_s)

    def _go_around(self, s: AircraftState) -> Controls:
        p = self.params
        glide = self.glide
        course = self.land_course_rad
        if glide is not None:
            a = (glide.aim_e_m - 5000 * math.sin(course), glide.aim_n_m - 5000 * math.cos(course))
            b = (glide.aim_e_m + 5000 * math.sin(course), glide.aim_n_m + 5000 * math.cos(course))
            accel, _ = gd.l1_line((self.e, self.n), self._vel(s), a, b, L1Params())
            target_alt = glide.aim_alt_msl_m + p.missed_approach_height_m
        else:
            accel, target_alt = 0.0, s.alt_msl_m + p.missed_approach_height_m
        if s.alt_msl_m >= target_alt - 5.0:
            centre = _Nav(self.e + 1000 * math.sin(course), self.n + 1000 * math.cos(course), target_alt)
            self.hold = centre
            self.landing_sequence = False
            self._set_phase(Phase.LOITER, s.time_s)
            return self._loiter(s, centre, p.loiter_radius_m, True)
        return self._fly(
            s, accel, p.final_bank_limit_deg, p.climb_rate_max_m_s, p.approach_speed_m_s, 0.5,
            thrust_override=1.0, pitch_limits_deg=(-5.0, 15.0),
        )

    def _takeoff(self, s: AircraftState) -> Controls:
        p = self.params
        item = self.mission.items[self.current]
        target_alt = item.alt_msl_m(self.home_alt_msl_m, self.terrain_at(s.lat_deg, s.lon_deg))
        line = self.takeoff_line
        assert line is not None and self.takeoff_course_rad is not None
        course = self.takeoff_course_rad
        # Done when airborne above the takeoff altitude (ArduPlane: relative altitude above the
        # item's), never on the wheels: a target at or below the ground is a climb to the
        # minimum height, not a takeoff completed on the runway.
        airborne = not s.on_ground and s.height_agl_m >= TAKEOFF_MIN_HEIGHT_M
        if airborne and s.alt_msl_m >= target_alt:
            self._advance(s)
            self.phase = Phase.CRUISE if self.phase is Phase.TAKEOFF else self.phase
            return self.tick(s)
        if s.on_ground and s.height_agl_m < 0.3:
            (ae, an), _ = line
            cross = (self.e - ae) * math.cos(course) - (self.n - an) * math.sin(course)
            heading_err = wrap_pi(course - s.yaw_rad)
            rotate = s.airspeed_m_s >= p.rotate_speed_m_s
            pitch_cmd = math.radians(p.takeoff_pitch_deg) if rotate else 0.0
            self.loops.climb.integral = pitch_cmd
            return Controls(
                elevator=self.loops.elevator_for_pitch(s, pitch_cmd, self.dt),
                aileron=self.loops.aileron_for_bank(s, 0.0, self.dt),
                rudder=clamp(self.loops.g.heading_k * heading_err - 0.03 * cross, -1, 1),
                throttle=1.0,
                flap=p.takeoff_flap,
                steering=self.loops.steering(cross, heading_err),
            )
        accel, _ = gd.l1_line((self.e, self.n), self._vel(s), line[0], line[1], L1Params())
        bank = 10.0 if s.height_agl_m < 30 else p.bank_limit_deg
        return self._fly(
            s, accel, bank, p.climb_rate_max_m_s, p.cruise_speed_m_s, p.takeoff_flap,
            thrust_override=1.0, pitch_limits_deg=(-5.0, 14.0),
        )
