"""Control loops: targets (bank, climb rate, airspeed, heading) in, surface commands out.

Classic cascaded PI loops, gain-scheduled on dynamic pressure so the same gains hold from the
flare to cruise. Integrators start from the surfaces' current positions when the autopilot
engages (bumpless transfer), so engaging in trimmed flight causes no transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot_stub.state import AircraftState

REFERENCE_SPEED_M_S = 22.0  # the speed the gains below were tuned at


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@dataclass
class PI:
    kp: float
    ki: float
    lo: float
    hi: float
    integral: float = 0.0

    def update(self, error: float, dt: float, scale: float = 1.0, freeze: bool = False) -> float:
        """Output clamped to [lo, hi]; the integrator stops when the output saturates in the
        direction of the error (anti-windup) or when frozen."""
        p = self.kp * scale * error
        out = p + self.integral
        saturated = (out >= self.hi and error > 0) or (out <= self.lo and error < 0)
        if not freeze and not saturated:
            self.integral = clamp(self.integral + self.ki * scale * error * dt, self.lo, self.hi)
        return clamp(p + self.integral, self.lo, self.hi)


@dataclass(frozen=True)
class Gains:
    # pitch attitude -> elevator (norm per rad), pitch rate damping (norm per rad/s)
    pitch_kp: float = 2.5
    pitch_ki: float = 1.5
    pitch_rate_kd: float = 0.35
    # climb-rate error -> pitch (rad per m/s)
    climb_kp: float = 0.045
    climb_ki: float = 0.025
    # altitude error -> climb rate (1/s)
    alt_kp: float = 0.35
    # airspeed error -> thrust demand (per m/s); > 0 throttle, < 0 airbrake
    speed_kp: float = 0.12
    speed_ki: float = 0.06
    # bank attitude -> aileron (norm per rad), roll rate damping
    roll_kp: float = 1.6
    roll_ki: float = 0.3
    roll_rate_kd: float = 0.15
    # yaw: sideslip (norm per rad) and yaw-rate damping around the coordinated rate
    yaw_beta_k: float = 3.0
    yaw_rate_kd: float = 1.2
    # heading hold with the rudder (decrab, ground), norm per rad
    heading_k: float = 1.8
    # nosewheel steering on the ground: cross-track (per m) and heading (per rad)
    steer_cross_k: float = 0.06
    steer_heading_k: float = 2.0


class Loops:
    """The inner and middle loops of the flight controller."""

    def __init__(self, gains: Gains | None = None) -> None:
        self.g = g = gains or Gains()
        self.pitch = PI(g.pitch_kp, g.pitch_ki, -1.0, 1.0)
        self.climb = PI(g.climb_kp, g.climb_ki, math.radians(-20.0), math.radians(20.0))
        self.speed = PI(g.speed_kp, g.speed_ki, -1.0, 1.0)
        self.roll = PI(g.roll_kp, g.roll_ki, -1.0, 1.0)

    def engage(self, elevator: float, pitch_rad: float, climb_rate_ff_pitch_rad: float, thrust_demand: float) -> None:
        """Bumpless transfer from the current surfaces and attitude."""
        # elevator = -(pitch PI) + kd*q  ->  the pitch integrator holds -elevator at q = 0
        self.pitch.integral = -elevator
        self.climb.integral = pitch_rad - climb_rate_ff_pitch_rad
        self.speed.integral = thrust_demand
        self.roll.integral = 0.0

    @staticmethod
    def q_scale(s: AircraftState) -> float:
        """Gain schedule: control power grows with dynamic pressure (~ airspeed squared)."""
        v = max(s.airspeed_m_s, 12.0)
        return clamp((REFERENCE_SPEED_M_S / v) ** 2, 0.3, 3.0)

    def elevator_for_pitch(self, s: AircraftState, pitch_cmd_rad: float, dt: float) -> float:
        k = self.q_scale(s)
        # Positive elevator pitches the nose down, hence the minus sign.
        out = -self.pitch.update(pitch_cmd_rad - s.pitch_rad, dt, k) + self.g.pitch_rate_kd * k * s.pitch_rate_rad_s
        return clamp(out, -1.0, 1.0)

    def pitch_for_climb(self, s: AircraftState, climb_cmd_m_s: float, ff_pitch_rad: float, dt: float) -> float:
        climb = -s.vel_down_m_s
        return ff_pitch_rad + self.climb.update(climb_cmd_m_s - climb, dt)

    def thrust_for_speed(
        self, s: AircraftState, speed_cmd_m_s: float, ff: float, dt: float, freeze: bool = False
    ) -> float:
        """Thrust demand in [-1, 1]: positive is throttle, negative deploys the airbrake."""
        return clamp(ff + self.speed.update(speed_cmd_m_s - s.airspeed_m_s, dt, freeze=freeze), -1.0, 1.0)

    def aileron_for_bank(self, s: AircraftState, bank_cmd_rad: float, dt: float) -> float:
        k = self.q_scale(s)
        out = self.roll.update(bank_cmd_rad - s.roll_rad, dt, k) - self.g.roll_rate_kd * k * s.roll_rate_rad_s
        return clamp(out, -1.0, 1.0)

    def rudder_coordinated(self, s: AircraftState) -> float:
        """Yaw damper and turn coordination: drive sideslip to zero and damp yaw rate around the
        rate of a coordinated turn at the current bank."""
        k = self.q_scale(s)
        v = max(s.airspeed_m_s, 10.0)
        r_turn = 9.80665 * math.tan(s.roll_rad) / v
        out = self.g.yaw_beta_k * k * s.beta_rad - self.g.yaw_rate_kd * k * (s.yaw_rate_rad_s - r_turn)
        return clamp(out, -1.0, 1.0)

    def rudder_for_heading(self, s: AircraftState, heading_err_rad: float) -> float:
        k = self.q_scale(s)
        out = self.g.heading_k * k * heading_err_rad - self.g.yaw_rate_kd * k * s.yaw_rate_rad_s
        return clamp(out, -1.0, 1.0)

    def steering(self, cross_track_m: float, heading_err_rad: float) -> float:
        """Nosewheel steering to the centreline: cross-track + right of the line steers left."""
        out = -self.g.steer_cross_k * cross_track_m + self.g.steer_heading_k * heading_err_rad
        return clamp(out, -1.0, 1.0)
