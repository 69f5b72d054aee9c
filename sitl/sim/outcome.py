"""What happened in a run, measured on the true runway: touchdown, crashes, glide path tracking,
the go-around; and the scenario's ``expect:`` criteria evaluated on that record.

The judging is kept apart from the flying: monitors only watch, and criteria only read the record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from autopilot_stub.autopilot import Autopilot
from autopilot_stub.guidance import Phase
from autopilot_stub.state import AircraftState, Controls
from sitl.config.scenario import Expect
from sitl.sim.flight import FlightModel
from sitl.sim.loop import Stop
from sitl.world.model import World

# Sink at touchdown: over HARD_LANDING a hard landing (an inspection of the gear, not a landing
# signed off), over GEAR_FAILURE the gear gives way: a crash. 3 m/s is about the 10 ft/s limit
# descent velocity light-aircraft gear is designed for (CS-23.473).
HARD_LANDING_SINK_M_S = 3.0
GEAR_FAILURE_SINK_M_S = 5.0
TDZ_MAX_M = 900.0
NEW_TOUCHDOWN_AIRBORNE_STEPS = 60  # airborne for half a second at 120 Hz: the next contact is a touchdown
CLIMBED_AWAY_M = 5.0  # after a takeoff above this, the wheels meeting the ground again is not a takeoff

# Every outcome a run can end with.
OUTCOMES = ("landed", "runway-excursion", "undershoot", "hard-landing", "crash", "go-around", "timeout")
LANDING_PHASES = frozenset({Phase.APPROACH, Phase.FINAL, Phase.FLARE, Phase.ROLLOUT, Phase.LANDED})


def touchdown_zone_m(world: World) -> float:
    """Length of the touchdown zone: 900 m (ICAO Annex 14 marks it to 900 m), or a third of the
    landing distance available on shorter runways."""
    return min(TDZ_MAX_M, world.runway.landing_distance_available_m / 3.0)


@dataclass(frozen=True)
class GearOnRunway:
    """Where the main gear is relative to the landing surface (threshold to far end, edge to edge)."""

    along_m: float
    cross_m: float
    half_track_m: float
    length_m: float  # landing distance available: threshold to far end
    width_m: float

    @property
    def before_threshold(self) -> bool:
        return self.along_m < 0.0

    @property
    def past_far_end(self) -> bool:
        return self.along_m > self.length_m

    @property
    def off_side(self) -> bool:
        return abs(self.cross_m) + self.half_track_m > self.width_m / 2.0

    @property
    def on_surface(self) -> bool:
        return not (self.before_threshold or self.past_far_end or self.off_side)

    def where(self) -> str:
        """Plain words for the position; built from the same tests as the flags."""
        side = "right" if self.cross_m >= 0 else "left"
        text = f"{self.along_m:.1f} m from the threshold, {abs(self.cross_m):.1f} m {side} of the centreline"
        if self.before_threshold:
            return text + f" ({-self.along_m:.1f} m short of the threshold)"
        if self.past_far_end:
            return text + f" ({self.along_m - self.length_m:.1f} m past the far end)"
        if self.off_side:
            edge = abs(self.cross_m) + self.half_track_m - self.width_m / 2.0
            return text + f" (outer main wheel {edge:.1f} m beyond the {side} edge)"
        return text + " (main gear on the runway)"


def gear_on_runway(world: World, along_m: float, cross_m: float, half_track_m: float) -> GearOnRunway:
    rw = world.runway
    return GearOnRunway(along_m, cross_m, half_track_m, rw.landing_distance_available_m, rw.width_m)


@dataclass
class Touchdown:
    time_s: float
    along_track_m: float
    cross_track_m: float
    sink_rate_m_s: float
    airspeed_m_s: float
    groundspeed_m_s: float
    pitch_deg: float
    roll_deg: float
    crab_deg: float
    on_runway: bool  # the main gear touched the surface between the threshold and the far end
    in_touchdown_zone: bool
    before_threshold: bool = False
    past_far_end: bool = False
    off_side: bool = False

    def as_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def touchdown_verdict(td: Touchdown, where: str) -> Stop | None:
    """The outcome a touchdown decides at once (None: it is a landing so far; the rollout
    decides). The text is made from the same flags the outcome is chosen by."""
    t = f"at {td.time_s:.1f} s"
    if td.sink_rate_m_s > GEAR_FAILURE_SINK_M_S:
        return Stop("crash", f"{t}: the gear failed, touching down at {td.sink_rate_m_s:.1f} m/s sink "
                             f"(limit {GEAR_FAILURE_SINK_M_S:g}), {where}")
    if td.before_threshold:
        return Stop("undershoot", f"{t}: touched down before the threshold, {where}")
    if td.past_far_end:
        return Stop("runway-excursion", f"{t}: overrun, touched down past the far end, {where}")
    if td.off_side:
        return Stop("runway-excursion", f"{t}: lateral, touched down off the side of the runway, {where}")
    if td.sink_rate_m_s > HARD_LANDING_SINK_M_S:
        return Stop("hard-landing", f"{t}: touched down at {td.sink_rate_m_s:.2f} m/s sink "
                                    f"(limit {HARD_LANDING_SINK_M_S:g}), {where}")
    return None


def rollout_verdict(time_s: float, gear: GearOnRunway) -> Stop | None:
    """During the rollout the main gear must stay on the runway."""
    if gear.past_far_end:
        return Stop("runway-excursion", f"at {time_s:.1f} s: overrun, ran off the far end, {gear.where()}")
    if gear.off_side or gear.before_threshold:
        return Stop("runway-excursion", f"at {time_s:.1f} s: lateral, ran off the runway, {gear.where()}")
    return None


def landed_verdict(td: Touchdown, stop_gear: GearOnRunway) -> Stop:
    """Stopped: landed only if both the touchdown and the place it stopped were on the runway."""
    late = rollout_verdict(td.time_s, stop_gear)
    if late is not None:
        return late
    if not td.on_runway:
        return touchdown_verdict(td, "") or Stop("runway-excursion", "touched down off the runway")
    return Stop("landed", f"touched down at {td.time_s:.1f} s {td.along_track_m:.1f} m past the threshold, "
                          f"{td.cross_track_m:+.1f} m cross, {td.sink_rate_m_s:.2f} m/s sink; "
                          f"stopped on the runway, {stop_gear.where()}")


def contact_cause(point: str, phase: Phase) -> str:
    """Why an airframe point touching the ground is a crash, in the words of an accident report:
    away from a takeoff or a landing it is controlled flight into terrain, whatever touched."""
    strike = "wing strike" if "wingtip" in point else f"{point} strike"
    what = f"{strike}: the {point} struck the ground ({phase.value})"
    if phase in LANDING_PHASES or phase is Phase.TAKEOFF:
        return what
    return f"controlled flight into terrain: {what}"


@dataclass
class Monitor:
    """Watches the flight at the FDM rate and the autopilot at its rate; raises Stop at the end.

    Ground contact is an event in every phase: an airframe point on the ground is a crash; the
    wheels on the ground outside the takeoff roll, a landing or a go-around over the runway are
    controlled flight into terrain; a touchdown is judged as it happens, and the rollout until the
    aircraft stops."""

    world: World
    autopilot: Autopilot
    touchdown: Touchdown | None = None
    touchdowns: int = 0
    go_around_time_s: float | None = None
    go_around_height_m: float | None = None
    go_around_reason: str | None = None
    min_height_after_go_around_m: float | None = None
    max_height_after_go_around_m: float | None = None
    glide_dev_deg: list[float] = field(default_factory=list)
    fpa_err_deg: list[float] = field(default_factory=list)
    _last_vdown: float = 0.0
    _airborne_steps: int = 0
    _max_height_m: float = 0.0
    _landed_since: float | None = None
    _events_seen: int = 0
    _half_track_m: float = 1.0

    # FDM rate -------------------------------------------------------------------------------
    def on_fdm_step(self, fm: FlightModel) -> None:
        phase = self.autopilot.phase
        hit = fm.structure_contact()
        if hit:
            raise Stop("crash", f"at {fm.time_s:.1f} s: {contact_cause(hit, phase)}")
        f = fm.fdm
        vdown = f["velocities/v-down-fps"] * 0.3048
        if math.isnan(vdown):
            raise Stop("crash", f"at {fm.time_s:.1f} s: flight dynamics diverged (NaN state)")
        self._half_track_m = fm.main_gear_half_track_m()
        on_main = fm.main_gear_on_ground()
        wheels = on_main or fm.wheels_on_ground()
        if not wheels:
            self._max_height_m = max(self._max_height_m, f["position/h-agl-ft"] * 0.3048 - 0.7)
        if wheels and phase not in LANDING_PHASES:
            self._wheels_outside_landing(fm, phase)
        if not on_main:
            self._airborne_steps += 1
        elif self._airborne_steps > NEW_TOUCHDOWN_AIRBORNE_STEPS:  # a new touchdown
            self._airborne_steps = 0
            self.touchdowns += 1
            if self.touchdown is None and phase in LANDING_PHASES:
                self._record_touchdown(fm.state(), self._last_vdown)
        self._last_vdown = vdown

    def _gear(self, s: AircraftState) -> GearOnRunway:
        rwy = self.world.geodetic_to_runway(s.lat_deg, s.lon_deg, s.alt_msl_m)
        return gear_on_runway(self.world, float(rwy[0]), float(rwy[1]), self._half_track_m)

    def _wheels_outside_landing(self, fm: FlightModel, phase: Phase) -> None:
        """Wheels on the ground outside a landing: the takeoff roll (on the runway), a touch and
        go in a go-around (on the runway); anything else is controlled flight into terrain."""
        s = fm.state()
        gear = self._gear(s)
        if phase is Phase.TAKEOFF and self._max_height_m < CLIMBED_AWAY_M:
            if not gear.on_surface and gear.along_m >= 0.0:
                verdict = rollout_verdict(s.time_s, gear)
                if verdict is not None:
                    raise Stop(verdict.reason, verdict.detail.replace("ran off", "ran off on the takeoff roll"))
            return
        if phase is Phase.GO_AROUND and gear.on_surface:
            return
        raise Stop("crash", f"at {s.time_s:.1f} s: controlled flight into terrain: the wheels met the ground "
                            f"({phase.value}), {gear.where()}")

    def _record_touchdown(self, s: AircraftState, sink: float) -> None:
        gear = self._gear(s)
        track = math.atan2(s.vel_east_m_s, s.vel_north_m_s)
        heading_err = math.degrees(math.atan2(math.sin(s.yaw_rad - track), math.cos(s.yaw_rad - track)))
        self.touchdown = td = Touchdown(
            time_s=s.time_s,
            along_track_m=gear.along_m,
            cross_track_m=gear.cross_m,
            sink_rate_m_s=sink,
            airspeed_m_s=s.airspeed_m_s,
            groundspeed_m_s=s.groundspeed_m_s,
            pitch_deg=math.degrees(s.pitch_rad),
            roll_deg=math.degrees(s.roll_rad),
            crab_deg=heading_err,
            on_runway=gear.on_surface,
            in_touchdown_zone=0.0 <= gear.along_m <= touchdown_zone_m(self.world),
            before_threshold=gear.before_threshold,
            past_far_end=gear.past_far_end,
            off_side=gear.off_side,
        )
        verdict = touchdown_verdict(td, gear.where())
        if verdict is not None:
            raise verdict

    # Autopilot rate -------------------------------------------------------------------------
    def on_tick(self, s: AircraftState, c: Controls) -> None:
        ap = self.autopilot
        phase = ap.phase
        if phase is Phase.FINAL and ap.glide is not None:
            self.glide_dev_deg.append(ap.glide.deviation_deg(ap.e, ap.n, s.alt_msl_m))
            vg = max(s.groundspeed_m_s, 1.0)
            fpa = math.degrees(math.atan2(-s.vel_down_m_s, vg))
            self.fpa_err_deg.append(fpa + math.degrees(ap.glide.glideslope_rad))
        # Whoever commanded it (the companion over MAVLink, the lost-link policy, a stabilised-
        # approach gate), a go-around shows in the autopilot's phase log.
        while self._events_seen < len(ap.events):
            e = ap.events[self._events_seen]
            self._events_seen += 1
            if e.kind == "command" and "go-around" in e.text and self.go_around_time_s is None:
                self.go_around_reason = e.text
            if self.go_around_time_s is None and e.kind == "phase" and e.text.endswith("-> go-around"):
                self.go_around_time_s = e.time_s
                self.go_around_height_m = s.height_agl_m
        if self.go_around_time_s is not None:
            h = s.height_agl_m
            lo, hi = self.min_height_after_go_around_m, self.max_height_after_go_around_m
            self.min_height_after_go_around_m = h if lo is None else min(h, lo)
            self.max_height_after_go_around_m = h if hi is None else max(h, hi)
        if ap.hold is not None and self.go_around_time_s is not None and s.time_s - self.go_around_time_s > 10.0:
            why = f" ({self.go_around_reason})" if self.go_around_reason else ""
            raise Stop("go-around", f"went around at {self.go_around_time_s:.1f} s, "
                                    f"{self.go_around_height_m or 0.0:.1f} m above the ground{why}; "
                                    "climbed away to the missed-approach altitude")
        if self.touchdown is not None and s.on_ground and phase in (Phase.FLARE, Phase.ROLLOUT, Phase.LANDED):
            verdict = rollout_verdict(s.time_s, self._gear(s))
            if verdict is not None:
                raise verdict
        if phase is Phase.LANDED:
            if self._landed_since is None:
                self._landed_since = s.time_s
            elif s.time_s - self._landed_since >= 1.0:
                if self.touchdown is None:  # stopped without a recorded touchdown: never airborne
                    raise Stop("crash", f"at {s.time_s:.1f} s: stopped without a recorded touchdown")
                raise landed_verdict(self.touchdown, self._gear(s))

    # Summaries ------------------------------------------------------------------------------
    def glideslope_summary(self) -> dict:
        def rms(xs: list[float]) -> float | None:
            return round(math.sqrt(sum(x * x for x in xs) / len(xs)), 4) if xs else None

        glide = self.autopilot.glide
        dev = self.glide_dev_deg
        return {
            "glideslope_deg": round(math.degrees(glide.glideslope_rad), 4) if glide else None,
            "capture_time_s": self.autopilot.capture_time_s,
            "deviation_deg_rms": rms(dev),
            "deviation_deg_max": round(max(abs(x) for x in dev), 4) if dev else None,
            "flight_path_error_deg_rms": rms(self.fpa_err_deg),
            "samples": len(self.glide_dev_deg),
        }

    def go_around_summary(self) -> dict | None:
        if self.go_around_time_s is None:
            return None
        return {
            "commanded_at_s": round(self.go_around_time_s, 4),
            "height_m": round(self.go_around_height_m or 0.0, 3),
            "min_height_after_m": round(self.min_height_after_go_around_m or 0.0, 3),
            "max_height_after_m": round(self.max_height_after_go_around_m or 0.0, 3),
            "touched_down": self.touchdown is not None,
            "reason": self.go_around_reason,
        }


def evaluate_criteria(
    expect: Expect, world: World, outcome: str, touchdown: Touchdown | None, glide: dict
) -> list[dict]:
    """Each criterion as {name, passed, expected, actual}."""
    out: list[dict] = []

    def add(name: str, passed: bool, expected: str, actual: object) -> None:
        out.append({"name": name, "passed": bool(passed), "expected": expected, "actual": actual})

    if expect.outcome is not None and expect.outcome != "any":
        add("outcome", outcome == expect.outcome, expect.outcome, outcome)
    if expect.touchdown is not None:
        box = expect.touchdown
        lo = 0.0 if box.along_min_m is None else box.along_min_m
        hi = touchdown_zone_m(world) if box.along_max_m is None else box.along_max_m
        cmax = world.runway.width_m / 4.0 if box.cross_max_m is None else box.cross_max_m
        if touchdown is None:
            add("touchdown_box", False, f"{lo:.0f}..{hi:.0f} m along, |cross| <= {cmax:.1f} m", "no touchdown")
        else:
            inside = lo <= touchdown.along_track_m <= hi and abs(touchdown.cross_track_m) <= cmax
            add(
                "touchdown_box",
                inside,
                f"{lo:.0f}..{hi:.0f} m along, |cross| <= {cmax:.1f} m",
                f"{touchdown.along_track_m:.1f} m along, {touchdown.cross_track_m:+.2f} m cross",
            )
    if expect.max_sink_rate_m_s is not None:
        actual = touchdown.sink_rate_m_s if touchdown else None
        add(
            "max_sink_rate",
            actual is not None and actual <= expect.max_sink_rate_m_s,
            f"<= {expect.max_sink_rate_m_s} m/s",
            round(actual, 3) if actual is not None else "no touchdown",
        )
    if expect.max_glideslope_error_deg_rms is not None:
        actual = glide.get("deviation_deg_rms")
        add(
            "glideslope_tracking",
            actual is not None and actual <= expect.max_glideslope_error_deg_rms,
            f"<= {expect.max_glideslope_error_deg_rms} deg RMS",
            actual,
        )
    return out
