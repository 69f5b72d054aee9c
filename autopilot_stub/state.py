"""What the flight controller reads (sensors) and what it returns (actuator commands).

SI units and radians throughout; the hall converts JSBSim's feet and knots into these in one
place (sitl/sim/flight.py).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class AircraftState:
    """Navigation solution and air data, as an autopilot's sensors would give them."""

    time_s: float
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    height_agl_m: float  # rangefinder / radar altimeter
    vel_north_m_s: float
    vel_east_m_s: float
    vel_down_m_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float  # true heading
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    airspeed_m_s: float  # calibrated
    alpha_rad: float
    beta_rad: float
    on_ground: bool  # weight on wheels, any gear leg

    @property
    def groundspeed_m_s(self) -> float:
        return (self.vel_north_m_s**2 + self.vel_east_m_s**2) ** 0.5


@dataclass(frozen=True, slots=True)
class Controls:
    """Normalised actuator commands.

    elevator: +1 trailing edge down (nose down); aileron: +1 rolls right; rudder: +1 yaws the nose
    right; steering: +1 nosewheel right; throttle, flap, speedbrake, brake: 0..1.
    """

    elevator: float = 0.0
    aileron: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0
    flap: float = 0.0
    speedbrake: float = 0.0
    brake: float = 0.0
    steering: float = 0.0
