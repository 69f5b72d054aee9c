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

HARD_LANDING_SINK_M_S = 5.0  # gear failure: the run counts as a crash
TDZ_MAX_M = 900.0


def touchdown_zone_m(world: World) -> float:
    """Length of the touchdown zone: 900 m (ICAO Annex 14 marks it to 900 m), or a third of the
    landing distance available on shorter runways."""
    return min(TDZ_MAX_M, world.runway.landing_distance_available_m / 3.0)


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
    on_runway: bool
    in_touchdown_zone: bool

    def as_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


@dataclass
class Monitor:
    """Watches the flight at the FDM rate and the autopilot at its rate; raises Stop at the end."""

    world: World
    autopilot: Autopilot
    touchdown: Touchdown | None = None
    touchdowns: int = 0
    go_around_time_s: float | None = None
    go_around_height_m: float | None = None
    min_height_after_go_around_m: float | None = None
    max_height_after_go_around_m: float | None = None
    glide_dev_deg: list[float] = field(default_factory=list)
    fpa_err_deg: list[float] = field(default_factory=list)
    _last_vdown: float = 0.0
    _airborne_steps: int = 0
    _landed_since: float | None = None
    _events_seen: int = 0

    # FDM rate -------------------------------------------------------------------------------
    def on_fdm_step(self, fm: FlightModel) -> None:
        hit = fm.structure_contact()
        if hit:
            raise Stop("crashed", f"the {hit} struck the ground")
        f = fm.fdm
        vdown = f["velocities/v-down-fps"] * 0.3048
        if math.isnan(vdown):
            raise Stop("crashed", "flight dynamics diverged (NaN state)")
        on_main = fm.main_gear_on_ground()
        if not on_main:
            self._airborne_steps += 1
        elif self._airborne_steps > 60:  # airborne for half a second: a new touchdown
            self._airborne_steps = 0
            self.touchdowns += 1
            if self.touchdown is None:
                self._record_touchdown(fm.state(), self._last_vdown)
        self._last_vdown = vdown

    def _record_touchdown(self, s: AircraftState, sink: float) -> None:
        rwy = self.world.geodetic_to_runway(s.lat_deg, s.lon_deg, s.alt_msl_m)
        along, cross = float(rwy[0]), float(rwy[1])
        track = math.atan2(s.vel_east_m_s, s.vel_north_m_s)
        heading_err = math.degrees(math.atan2(math.sin(s.yaw_rad - track), math.cos(s.yaw_rad - track)))
        self.touchdown = Touchdown(
            time_s=s.time_s,
            along_track_m=along,
            cross_track_m=cross,
            sink_rate_m_s=sink,
            airspeed_m_s=s.airspeed_m_s,
            groundspeed_m_s=s.groundspeed_m_s,
            pitch_deg=math.degrees(s.pitch_rad),
            roll_deg=math.degrees(s.roll_rad),
            crab_deg=heading_err,
            on_runway=self.world.on_paved_surface(along, cross),
            in_touchdown_zone=0.0 <= along <= touchdown_zone_m(self.world),
        )
        if sink > HARD_LANDING_SINK_M_S:
            raise Stop("crashed", f"hard landing at {sink:.1f} m/s sink")

    # Autopilot rate -------------------------------------------------------------------------
    def on_tick(self, s: AircraftState, c: Controls) -> None:
        ap = self.autopilot
        phase = ap.phase
        if phase is Phase.FINAL and ap.glide is not None:
            self.glide_dev_deg.append(ap.glide.deviation_deg(ap.e, ap.n, s.alt_msl_m))
            vg = max(s.groundspeed_m_s, 1.0)
            fpa = math.degrees(math.atan2(-s.vel_down_m_s, vg))
            self.fpa_err_deg.append(fpa + math.degrees(ap.glide.glideslope_rad))
        # Whoever commanded it (the companion over MAVLink, the lost-link policy), a go-around
        # shows in the autopilot's phase log.
        while self._events_seen < len(ap.events):
            e = ap.events[self._events_seen]
            self._events_seen += 1
            if self.go_around_time_s is None and e.kind == "phase" and e.text.endswith("-> go-around"):
                self.go_around_time_s = e.time_s
                self.go_around_height_m = s.height_agl_m
        if self.go_around_time_s is not None:
            h = s.height_agl_m
            lo, hi = self.min_height_after_go_around_m, self.max_height_after_go_around_m
            self.min_height_after_go_around_m = h if lo is None else min(h, lo)
            self.max_height_after_go_around_m = h if hi is None else max(h, hi)
        if ap.hold is not None and self.go_around_time_s is not None and s.time_s - self.go_around_time_s > 10.0:
            raise Stop("go-around", "climbed away to the missed-approach altitude")
        if phase is Phase.LANDED:
            if self._landed_since is None:
                self._landed_since = s.time_s
            elif s.time_s - self._landed_since >= 1.0:
                raise Stop("landed", "stopped on the runway" if self._on_runway(s) else "stopped off the runway")

    def _on_runway(self, s: AircraftState) -> bool:
        rwy = self.world.geodetic_to_runway(s.lat_deg, s.lon_deg, s.alt_msl_m)
        return self.world.on_paved_surface(float(rwy[0]), float(rwy[1]))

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
