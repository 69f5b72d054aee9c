"""JSBSim flies the aircraft. This module is the one place where JSBSim's feet, knots and
property names meet the SI state of autopilot_stub/.

Traps handled here (see ../shared/specs/jsbsim.md): ``run_ic()`` and trimming reset the steady
wind, and turbulence must not be on while trimming, so the atmosphere is applied after the trim.
JSBSim's own trim needs an engine to adjust and our model's motors are external forces, so we trim
with a small Newton solve on (alpha, elevator, thrust-or-airbrake) of our own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jsbsim
import numpy as np

from autopilot_stub.state import AircraftState, Controls
from sitl.config import paths

FT = 0.3048
KT = 0.514444
AIRCRAFT_ROOT = paths.aircraft_dir().parent  # holds aircraft/<model>/<model>.xml
FDM_RATE_HZ = 120.0

# MIL-F-8785C low-altitude turbulence: intensity scales with the wind at 20 ft; these are the
# reference winds of light, moderate and severe turbulence, and JSBSim's severity index for each
# (its probability-of-exceedance table, used above 2000 ft).
TURBULENCE = {
    "none": (0.0, 0),
    "light": (15.0, 3),
    "moderate": (30.0, 4),
    "severe": (45.0, 6),
}

_jsbsim_quiet = False



def _quiet() -> None:
    global _jsbsim_quiet
    if not _jsbsim_quiet:
        jsbsim.FGJSBBase().debug_lvl = 0  # no banner on stdout
        _jsbsim_quiet = True


@dataclass(frozen=True)
class Trim:
    alpha_deg: float
    elevator: float
    throttle: float
    speedbrake: float
    converged: bool
    residual: float


class FlightModel:
    """A JSBSim instance of one aircraft model, stepped at a fixed rate."""

    def __init__(self, aircraft: str = "ultra", rate_hz: float = FDM_RATE_HZ) -> None:
        _quiet()
        self.aircraft = aircraft
        self.dt = 1.0 / rate_hz
        fdm = jsbsim.FGFDMExec(str(AIRCRAFT_ROOT), None)
        fdm.set_debug_level(0)
        fdm.set_aircraft_path("aircraft")
        if not fdm.load_model(aircraft):
            raise RuntimeError(f"JSBSim could not load aircraft '{aircraft}' from {AIRCRAFT_ROOT / 'aircraft'}")
        fdm.set_dt(self.dt)
        self.fdm = fdm
        self._n_gear = 3
        self._structure_units = range(3, 7)
        self.terrain_elevation_m = 0.0
        self._heading_deg = 0.0
        self._t0 = 0.0
        self._settle_steps = int(3.0 * rate_hz)  # 9 motor-lag time constants

    # Initial conditions --------------------------------------------------------------------
    def _place(self, lat_deg: float, lon_deg: float, terrain_elevation_m: float, seed: int):  # -> FGFDMExec
        """The initial conditions every start shares: seed, position, the terrain under it."""
        fdm = self.fdm
        self.terrain_elevation_m = terrain_elevation_m
        fdm["simulation/randomseed"] = seed
        fdm["ic/lat-geod-deg"] = lat_deg
        fdm["ic/long-gc-deg"] = lon_deg
        fdm["ic/terrain-elevation-ft"] = terrain_elevation_m / FT
        return fdm

    def initialise_airborne(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_msl_m: float,
        terrain_elevation_m: float,
        heading_deg: float,
        airspeed_m_s: float,
        gamma_deg: float,
        flap: float,
        seed: int,
    ) -> Trim:
        """Place the aircraft in steady flight on the given path and trim it there."""
        fdm = self._place(lat_deg, lon_deg, terrain_elevation_m, seed)
        fdm["ic/h-sl-ft"] = alt_msl_m / FT
        fdm["ic/phi-deg"] = 0.0
        fdm["ic/beta-deg"] = 0.0
        fdm["ic/vc-kts"] = airspeed_m_s / KT
        fdm["ic/gamma-deg"] = gamma_deg
        fdm["fcs/flap-cmd-norm"] = flap
        self._heading_deg = heading_deg
        return self._trim(gamma_deg)

    def initialise_on_ground(
        self, lat_deg: float, lon_deg: float, terrain_elevation_m: float, heading_deg: float, seed: int
    ) -> None:
        """Place the aircraft at rest on its wheels."""
        fdm = self._place(lat_deg, lon_deg, terrain_elevation_m, seed)
        fdm["ic/h-agl-ft"] = 0.70 / FT  # gear legs are 0.7 m below the CG
        fdm["ic/psi-true-deg"] = heading_deg
        fdm["ic/vc-kts"] = 0.0
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/alpha-deg"] = 0.0
        fdm["ic/theta-deg"] = 0.0
        fdm["fcs/throttle-cmd-norm"] = 0.0
        fdm["fcs/left-brake-cmd-norm"] = 1.0
        fdm["fcs/right-brake-cmd-norm"] = 1.0
        fdm.run_ic()
        for _ in range(int(2.0 / self.dt)):  # let the gear settle before anything moves
            fdm.run()
        self._t0 = fdm["simulation/sim-time-sec"]

    _INTEGRATORS = (
        "simulation/integrator/rate/rotational",
        "simulation/integrator/rate/translational",
        "simulation/integrator/position/rotational",
        "simulation/integrator/position/translational",
    )

    def _residual(self, x: np.ndarray, gamma_deg: float) -> np.ndarray:
        """Body accelerations at the initial condition with these controls, once the actuators
        (rate limits, motor lag) have reached them: the state is frozen by switching JSBSim's
        integrators off while the flight controls settle."""
        alpha, elevator, u = x
        fdm = self.fdm
        fdm["ic/alpha-deg"] = alpha
        fdm["ic/gamma-deg"] = gamma_deg
        fdm["ic/psi-true-deg"] = self._heading_deg  # last: setting the other angles resets it
        fdm["fcs/elevator-cmd-norm"] = elevator
        fdm["fcs/throttle-cmd-norm"] = max(u, 0.0)
        fdm["fcs/speedbrake-cmd-norm"] = max(-u, 0.0)
        fdm.run_ic()
        saved = [fdm[p] for p in self._INTEGRATORS]
        for p in self._INTEGRATORS:
            fdm[p] = 0
        for _ in range(self._settle_steps):
            fdm.run()
        for p, v in zip(self._INTEGRATORS, saved, strict=True):
            fdm[p] = v
        return np.array(
            [
                fdm["accelerations/udot-ft_sec2"] * FT,
                fdm["accelerations/wdot-ft_sec2"] * FT,
                fdm["accelerations/qdot-rad_sec2"] * 10.0,  # weight pitch so all three count
            ]
        )

    def _trim(self, gamma_deg: float) -> Trim:
        """Newton's method with a finite-difference Jacobian; 'u' > 0 is throttle, < 0 airbrake."""
        x = np.array([3.0, 0.0, 0.2])
        lo, hi = np.array([-5.0, -1.0, -1.0]), np.array([14.0, 1.0, 1.0])
        steps = np.array([0.05, 0.005, 0.005])
        r = self._residual(x, gamma_deg)
        for _ in range(30):
            if float(np.linalg.norm(r)) < 1e-4:
                break
            jac = np.empty((3, 3))
            for i in range(3):
                xp = x.copy()
                xp[i] += steps[i]
                jac[:, i] = (self._residual(xp, gamma_deg) - r) / steps[i]
            try:
                dx = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                break
            x = np.clip(x + dx, lo, hi)
            r = self._residual(x, gamma_deg)
        res = float(np.linalg.norm(r))
        # Settling ran with frozen integrators, so the Earth turned under the aircraft and the
        # clock advanced: start again from the initial conditions. The actuators keep the
        # positions they settled to, so the first step is in trim.
        self._residual(x, gamma_deg)  # settle the actuators at the solution...
        # ...then restore the state: with frozen integrators the Earth turned under the aircraft.
        # run_ic() keeps the actuator positions. JSBSim's clock ran on while settling, so our time
        # starts now (resetting JSBSim's clock would also reset the actuators).
        self.fdm.run_ic()
        self._t0 = self.fdm["simulation/sim-time-sec"]
        return Trim(
            alpha_deg=float(x[0]),
            elevator=float(x[1]),
            throttle=max(float(x[2]), 0.0),
            speedbrake=max(-float(x[2]), 0.0),
            converged=res < 1e-3,
            residual=res,
        )

    # Atmosphere ----------------------------------------------------------------------------
    def set_wind(self, north_m_s: float, east_m_s: float, down_m_s: float = 0.0) -> None:
        """Steady wind as the velocity of the air (where it blows to), NED."""
        self.fdm["atmosphere/wind-north-fps"] = north_m_s / FT
        self.fdm["atmosphere/wind-east-fps"] = east_m_s / FT
        self.fdm["atmosphere/wind-down-fps"] = down_m_s / FT

    def set_turbulence(self, severity: str, steady_wind_kt: float) -> None:
        """Milspec (Dryden) turbulence; intensity from the wind at 20 ft, at least the severity's."""
        ref_kt, index = TURBULENCE[severity]
        if index == 0:
            self.fdm["atmosphere/turb-type"] = 0
            return
        self.fdm["atmosphere/turb-type"] = 3
        self.fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = max(ref_kt, steady_wind_kt) * KT / FT
        self.fdm["atmosphere/turbulence/milspec/severity"] = index

    def start_gust(self, north_m_s: float, east_m_s: float, rise_s: float, hold_s: float, decay_s: float) -> None:
        """A (1 - cos) gust in the local NED frame, on top of the steady wind and turbulence."""
        fdm = self.fdm
        magnitude = math.hypot(north_m_s, east_m_s)
        if magnitude <= 0.0:
            return
        fdm["atmosphere/cosine-gust/startup-duration-sec"] = rise_s
        fdm["atmosphere/cosine-gust/steady-duration-sec"] = hold_s
        fdm["atmosphere/cosine-gust/end-duration-sec"] = decay_s
        fdm["atmosphere/cosine-gust/magnitude-ft_sec"] = magnitude / FT
        fdm["atmosphere/cosine-gust/frame"] = 3  # local NED
        fdm["atmosphere/cosine-gust/X-velocity-ft_sec"] = north_m_s / magnitude
        fdm["atmosphere/cosine-gust/Y-velocity-ft_sec"] = east_m_s / magnitude
        fdm["atmosphere/cosine-gust/Z-velocity-ft_sec"] = 0.0
        fdm["atmosphere/cosine-gust/start"] = 1

    def total_wind_ned_m_s(self) -> tuple[float, float, float]:
        f = self.fdm
        return (
            f["atmosphere/total-wind-north-fps"] * FT,
            f["atmosphere/total-wind-east-fps"] * FT,
            f["atmosphere/total-wind-down-fps"] * FT,
        )

    # Stepping ------------------------------------------------------------------------------
    def apply(self, c: Controls) -> None:
        f = self.fdm
        f["fcs/elevator-cmd-norm"] = c.elevator
        f["fcs/aileron-cmd-norm"] = c.aileron
        f["fcs/rudder-cmd-norm"] = c.rudder
        f["fcs/throttle-cmd-norm"] = c.throttle
        f["fcs/flap-cmd-norm"] = c.flap
        f["fcs/speedbrake-cmd-norm"] = c.speedbrake
        f["fcs/left-brake-cmd-norm"] = c.brake
        f["fcs/right-brake-cmd-norm"] = c.brake
        f["fcs/steer-cmd-norm"] = c.steering

    def step(self) -> None:
        if not self.fdm.run():
            raise RuntimeError("JSBSim stopped")

    @property
    def time_s(self) -> float:
        return self.fdm["simulation/sim-time-sec"] - self._t0

    def state(self) -> AircraftState:
        f = self.fdm
        deg = math.radians(1.0)
        return AircraftState(
            time_s=f["simulation/sim-time-sec"] - self._t0,
            lat_deg=f["position/lat-geod-deg"],
            lon_deg=f["position/long-gc-deg"],
            alt_msl_m=f["position/h-sl-ft"] * FT,
            height_agl_m=f["position/h-agl-ft"] * FT - 0.70,  # wheels above ground
            vel_north_m_s=f["velocities/v-north-fps"] * FT,
            vel_east_m_s=f["velocities/v-east-fps"] * FT,
            vel_down_m_s=f["velocities/v-down-fps"] * FT,
            roll_rad=f["attitude/phi-deg"] * deg,
            pitch_rad=f["attitude/theta-deg"] * deg,
            yaw_rad=f["attitude/psi-deg"] * deg,
            roll_rate_rad_s=f["velocities/p-rad_sec"],
            pitch_rate_rad_s=f["velocities/q-rad_sec"],
            yaw_rate_rad_s=f["velocities/r-rad_sec"],
            airspeed_m_s=f["velocities/vc-kts"] * KT,
            alpha_rad=f["aero/alpha-rad"],
            beta_rad=f["aero/beta-rad"],
            on_ground=self.wheels_on_ground(),
        )

    def wheels_on_ground(self) -> bool:
        f = self.fdm
        return bool(f["gear/unit[0]/WOW"] or f["gear/unit[1]/WOW"] or f["gear/unit[2]/WOW"])

    def main_gear_half_track_m(self) -> float:
        """Half the distance between the main wheels, from the model's contact points."""
        f = self.fdm
        return abs(f["gear/unit[1]/y-position"] - f["gear/unit[2]/y-position"]) * 0.0254 / 2.0

    def main_gear_on_ground(self) -> bool:
        return bool(self.fdm["gear/unit[1]/WOW"] or self.fdm["gear/unit[2]/WOW"])

    def structure_contact(self) -> str | None:
        """Name of an airframe point touching the ground (a crash), or None."""
        names = ("tail", "nose", "left wingtip", "right wingtip")
        for name, unit in zip(names, self._structure_units, strict=True):
            if self.fdm[f"contact/unit[{unit}]/WOW"]:
                return name
        return None
