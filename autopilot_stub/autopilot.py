"""The flight controller: mission executor and flight-phase machine over the guidance laws and
control loops. ``tick(state) -> Controls`` at a fixed rate; commands (go-around) may arrive at
any time between ticks.
"""

from __future__ import annotations

import math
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
    waypoint_radius_m: float = 40.0
    loiter_radius_m: float = 80.0
    brake: float = 0.6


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

    def _load(self, mission: ms.Mission) -> None:
        self.mission = mission
        home = mission.home
        self.home_alt_msl_m = home.alt_m
        self.frame = EnuFrame(home.lat_deg, home.lon_deg, home.alt_m)
        self.nav: list[_Nav | None] = []
        for it in mission.items:
            if it.is_nav or it.seq == 0:
                e, n, _ = self.frame.to_enu(it.lat_deg, it.lon_deg, 0.0)
                self.nav.append(_Nav(float(e), float(n), it.alt_msl_m(self.home_alt_msl_m)))
            else:
                self.nav.append(None)

    # Mission and mode changes from the ground station ----------------------------------------
    def set_mission(self, mission: ms.Mission) -> None:
        """Replace the mission (an upload). Flying on: the current item keeps its index where it
        still exists, as ArduPilot does."""
        ms.validate(mission)
        self._load(mission)
        self.current = min(self.current, len(mission) - 1)
        self.glide = None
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
            return self._loiter(s, self.hold, self.params.loiter_radius_m, True)
        item = self.mission.items[self.current] if self.current < len(self.mission) else None
        if item is None:
            last = self.prev
            return self._loiter(s, last, self.params.loiter_radius_m, True)
        if item.command == ms.NAV_LAND:
            return self._land(s, item)
        if item.command in (ms.NAV_LOITER_TIME, ms.NAV_LOITER_TURNS, ms.NAV_LOITER_UNLIM):
            radius = abs(item.param3) or self.params.loiter_radius_m
            return self._loiter_item(s, item, radius)
        if item.command == ms.NAV_TAKEOFF:  # already airborne: treat as a climb to its altitude
            return self._waypoint(s, self.prev, _Nav(self.e, self.n, item.alt_msl_m(self.home_alt_msl_m)))
        return self._waypoint(s, self.prev, self.nav[self.current])  # type: ignore[arg-type]

    # Mission sequencing -----------------------------------------------------------------------
    def _previous_nav(self, index: int) -> _Nav | None:
        for i in range(index - 1, -1, -1):
            if self.nav[i] is not None and (i == 0 or self.mission.items[i].is_nav):
                return self.nav[i]
        return None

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

    def _advance(self, s: AircraftState) -> None:
        nav = self.nav[self.current]
        if nav is not None:
            self.prev = nav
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
        if cmd in (ms.NAV_LOITER_TIME, ms.NAV_LOITER_TURNS, ms.NAV_LOITER_UNLIM):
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
        if dist < p.waypoint_radius_m or along >= leg:
            self._advance(s)
            return self.tick(s) if self.phase is not Phase.LANDED else self._rollout(s)
        if leg > 1:
            accel, _ = gd.l1_line(pos, self._vel(s), (a.e, a.n), (b.e, b.n), L1Params())
        else:
            accel = 0.0
        frac = clamp(along / leg, 0.0, 1.0) if leg > 1 else 1.0
        alt_target = a.alt_msl_m + (b.alt_msl_m - a.alt_msl_m) * frac
        climb = self._climb_to(s, alt_target)
        return self._fly(s, accel, p.bank_limit_deg, climb, self._speed_target(), self._flap())

    def _loiter_item(self, s: AircraftState, item: ms.MissionItem, radius: float) -> Controls:
        centre = self.nav[self.current]
        assert centre is not None
        st = self.loiter
        rx, ry = self.e - centre.e, self.n - centre.n
        dist = math.hypot(rx, ry)
        if not st.entered and abs(dist - radius) < 0.25 * radius:
            st.entered, st.start_time_s = True, s.time_s
        if st.entered:
            bearing = math.atan2(rx, ry)
            if st.last_bearing is not None:
                st.angle_rad += abs(wrap_pi(bearing - st.last_bearing))
            st.last_bearing = bearing
            done = (item.command == ms.NAV_LOITER_TIME and s.time_s - st.start_time_s >= item.param1) or (
                item.command == ms.NAV_LOITER_TURNS and st.angle_rad >= 2 * math.pi * item.param1
            )
            if done:
                self._advance(s)
                return self.tick(s)
        return self._loiter(s, centre, radius, item.param3 >= 0)

    def _loiter(self, s: AircraftState, centre: _Nav, radius: float, clockwise: bool) -> Controls:
        accel, _ = gd.l1_loiter((self.e, self.n), self._vel(s), (centre.e, centre.n), radius, clockwise, L1Params())
        climb = self._climb_to(s, centre.alt_msl_m)
        return self._fly(s, accel, self.params.bank_limit_deg, climb, self._speed_target(), self._flap())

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
            self.glide = GlidePath(land.e, land.n, land.alt_msl_m, course, math.radians(p.glideslope_deg))
            self.landing_sequence = True
        glide = self.glide
        far = (land.e + 5000 * math.sin(course), land.n + 5000 * math.cos(course))
        accel, _ = gd.l1_line((self.e, self.n), self._vel(s), (a.e, a.n), far,
                              L1Params(period_s=self.params.final_l1_period_s))
        vg_along = s.vel_east_m_s * math.sin(course) + s.vel_north_m_s * math.cos(course)
        glide_alt = glide.target_alt_msl_m(self.e, self.n)
        tan_gs = math.tan(glide.glideslope_rad)

        if self.phase is Phase.APPROACH:
            if s.alt_msl_m >= glide_alt - 2.0:
                self.capture_time_s = s.time_s
                self._set_phase(Phase.FINAL, s.time_s)
            else:
                climb = self._climb_to(s, min(a.alt_msl_m, glide_alt))
                return self._fly(s, accel, p.bank_limit_deg, climb, p.approach_speed_m_s, p.land_flap)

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
                bank = p.final_bank_limit_deg if s.height_agl_m > 15 else p.flare_bank_limit_deg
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
        target_alt = item.alt_msl_m(self.home_alt_msl_m)
        line = self.takeoff_line
        assert line is not None and self.takeoff_course_rad is not None
        course = self.takeoff_course_rad
        if s.alt_msl_m >= target_alt - 5.0:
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
