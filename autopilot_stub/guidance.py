"""Guidance laws: where to go, as lateral-acceleration, climb-rate and speed targets.

Pure functions on a local East-North frame (metres). The flight-phase machine that chooses among
them lives in autopilot.py; the loops that turn targets into surface commands in control.py.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

G = 9.80665


class Phase(enum.Enum):
    """Named flight phases, in the order a landing passes through them."""

    TAKEOFF = "takeoff"
    CRUISE = "cruise"
    LOITER = "loiter"
    APPROACH = "approach"  # on the landing leg, before the glide path is captured
    FINAL = "final"  # on the glide path
    FLARE = "flare"
    ROLLOUT = "rollout"
    GO_AROUND = "go-around"
    LANDED = "landed"


AIRBORNE_LANDING_PHASES = frozenset({Phase.APPROACH, Phase.FINAL, Phase.FLARE})


@dataclass(frozen=True)
class L1Params:
    period_s: float = 17.0
    damping: float = 0.75


def l1_distance(groundspeed_m_s: float, p: L1Params) -> float:
    """L1 look-ahead distance (Park, Deyst & How 2004): L1 = zeta * T * V / pi."""
    return max(p.damping * p.period_s * groundspeed_m_s / math.pi, 20.0)


def l1_line(
    pos: tuple[float, float],
    vel: tuple[float, float],
    a: tuple[float, float],
    b: tuple[float, float],
    p: L1Params,
) -> tuple[float, float]:
    """Lateral acceleration (m/s^2, + right) to follow the line a->b, and the signed cross-track
    error (m, + right of the line). Positions and velocities are (east, north)."""
    vg = math.hypot(vel[0], vel[1])
    ux, uy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(ux, uy)
    if length < 1e-6:
        return 0.0, 0.0
    ux, uy = ux / length, uy / length
    dx, dy = pos[0] - a[0], pos[1] - a[1]
    cross = dx * uy - dy * ux  # + right of track (east-north frame, looking along a->b)
    if vg < 1.0:
        return 0.0, cross
    l1 = l1_distance(vg, p)
    # Aim point on the line L1 ahead; eta is the angle between velocity and the line to it.
    along = dx * ux + dy * uy
    xtrack = max(min(cross, l1 * 0.999), -l1 * 0.999)
    ahead = math.sqrt(l1 * l1 - xtrack * xtrack)
    tx = a[0] + ux * (along + ahead) - pos[0]
    ty = a[1] + uy * (along + ahead) - pos[1]
    eta = math.atan2(vel[0] * ty - vel[1] * tx, vel[0] * tx + vel[1] * ty)  # + target to the right... of velocity
    eta = max(min(-eta, math.pi / 2), -math.pi / 2)
    accel = 2.0 * vg * vg / l1 * math.sin(eta)
    return accel, cross


def l1_loiter(
    pos: tuple[float, float],
    vel: tuple[float, float],
    centre: tuple[float, float],
    radius_m: float,
    clockwise: bool,
    p: L1Params,
) -> tuple[float, float]:
    """Lateral acceleration (+ right) to circle ``centre``, and the radial error (m, + outside)."""
    vg = max(math.hypot(vel[0], vel[1]), 1.0)
    rx, ry = pos[0] - centre[0], pos[1] - centre[1]
    dist = math.hypot(rx, ry)
    err = dist - radius_m
    if dist < 1e-3:
        return 0.0, err
    # Tangent direction of the circle at our bearing from the centre.
    sign = 1.0 if clockwise else -1.0
    tx, ty = sign * ry / dist, -sign * rx / dist
    # Desired track: tangent bent towards the circle by the radial error (capture), plus the
    # centripetal acceleration of the circle itself.
    l1 = l1_distance(vg, p)
    bend = math.atan2(err, l1 * 0.5)
    cb, sb = math.cos(bend * sign), math.sin(bend * sign)
    dx, dy = tx * cb + ty * sb, -tx * sb + ty * cb
    track_err = math.atan2(vel[0] * dy - vel[1] * dx, vel[0] * dx + vel[1] * dy)
    centripetal = vg * vg / max(radius_m, 1.0) * sign if abs(err) < l1 else 0.0
    accel = 2.0 * vg * vg / l1 * math.sin(max(min(-track_err, math.pi / 2), -math.pi / 2)) + centripetal
    return accel, err


def bank_for_accel(accel_m_s2: float, limit_rad: float) -> float:
    """Coordinated-turn bank angle for a lateral acceleration."""
    return max(min(math.atan2(accel_m_s2, G), limit_rad), -limit_rad)


@dataclass(frozen=True)
class GlidePath:
    """A straight glide path to an aim point on the ground, along a course."""

    aim_e_m: float
    aim_n_m: float
    aim_alt_msl_m: float
    course_rad: float  # direction of the landing (true)
    glideslope_rad: float

    def distance_to_aim_m(self, e: float, n: float) -> float:
        """Along-course distance still to fly to the aim point (negative once past it)."""
        return (self.aim_e_m - e) * math.sin(self.course_rad) + (self.aim_n_m - n) * math.cos(self.course_rad)

    def target_alt_msl_m(self, e: float, n: float) -> float:
        return self.aim_alt_msl_m + max(self.distance_to_aim_m(e, n), 0.0) * math.tan(self.glideslope_rad)

    def deviation_deg(self, e: float, n: float, alt_msl_m: float) -> float:
        """Angular deviation above (+) the glide path as seen from the aim point, like an ILS."""
        d = max(self.distance_to_aim_m(e, n), 1.0)
        return math.degrees(math.atan2(alt_msl_m - self.aim_alt_msl_m, d) - self.glideslope_rad)


def flare_sink_target(height_m: float, tau_s: float, touchdown_sink_m_s: float) -> float:
    """Exponential flare: sink rate proportional to height, plus a small touchdown sink so the
    wheels do meet the ground (m/s, positive down)."""
    return max(height_m, 0.0) / tau_s + touchdown_sink_m_s


def auto_flare_height_m(sink_rate_m_s: float, tau_s: float) -> float:
    """Flare height for a sink rate: start tau seconds' worth of sink above the ground."""
    return min(max(sink_rate_m_s * tau_s, 3.0), 15.0)
