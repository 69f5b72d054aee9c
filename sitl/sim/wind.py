"""The scenario's wind as the flight model takes it: the steady wind and a seeded gust schedule."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.config.scenario import Scenario
from sitl.sim.flight import KT
from sitl.world.model import World


def wind_ned_m_s(sc: Scenario, world: World) -> tuple[float, float]:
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


def gust_schedule(sc: Scenario, world: World, rng: np.random.Generator) -> list[Gust]:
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
