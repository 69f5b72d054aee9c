import math

import pytest

from autopilot_stub.state import Controls
from sitl.sim.flight import KT, FlightModel


@pytest.mark.parametrize("gamma_deg", [-4.0, -6.0, -8.0, -10.0])
def test_trims_every_glideslope_and_stays_there(gamma_deg):
    fm = FlightModel()
    trim = fm.initialise_airborne(52.8, -4.13, 400.0, 6.0, 170.0, 22.0, gamma_deg, 1.0, seed=1)
    assert trim.converged, trim
    assert trim.throttle < 1.0 and trim.speedbrake < 1.0  # margin left for control
    if gamma_deg <= -8.0:
        assert trim.speedbrake > 0.0  # steep paths need the airbrake
    fm.apply(Controls(elevator=trim.elevator, throttle=trim.throttle, speedbrake=trim.speedbrake, flap=1.0))
    s0 = fm.state()
    assert s0.time_s == 0.0
    assert math.degrees(s0.yaw_rad) == pytest.approx(170.0, abs=1e-6)
    for _ in range(120 * 3):  # 3 s open loop
        fm.step()
    s = fm.state()
    assert s.airspeed_m_s == pytest.approx(22.0, abs=0.3)
    fpa = math.degrees(math.atan2(-s.vel_down_m_s, s.groundspeed_m_s))
    assert fpa == pytest.approx(gamma_deg, abs=0.3)


def test_wind_set_after_trim_is_kept():
    # run_ic() and trim reset the steady wind; ours is applied after and must be in effect.
    fm = FlightModel()
    fm.initialise_airborne(52.8, -4.13, 400.0, 6.0, 170.0, 22.0, -6.0, 1.0, seed=1)
    fm.set_wind(-5.0, 0.0)
    fm.step()
    n, e, d = fm.total_wind_ned_m_s()
    assert n == pytest.approx(-5.0, abs=1e-6) and e == pytest.approx(0.0, abs=1e-6)


def _turbulent_trace(seed):
    fm = FlightModel()
    fm.initialise_airborne(52.8, -4.13, 400.0, 6.0, 170.0, 22.0, -6.0, 1.0, seed=seed)
    fm.set_wind(0.0, -10 * KT)
    fm.set_turbulence("light", 10.0)
    out = []
    for _ in range(600):
        fm.step()
        out.append(fm.total_wind_ned_m_s())
    return out


def test_turbulence_is_real_and_seeded():
    a, b, c = _turbulent_trace(7), _turbulent_trace(7), _turbulent_trace(8)
    assert a == b  # bit for bit with the same seed
    assert a != c
    east = [w[1] for w in a]
    assert max(east) - min(east) > 0.2  # it really moves the air
    assert all(math.isfinite(x) for w in a for x in w)


def test_on_ground_start_rests_on_the_wheels():
    fm = FlightModel()
    fm.initialise_on_ground(52.8145, -4.13, 6.1, 170.0, seed=1)
    s = fm.state()
    assert s.on_ground and fm.structure_contact() is None
    assert abs(s.height_agl_m) < 0.1 and s.groundspeed_m_s < 0.05
