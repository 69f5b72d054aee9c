"""Thrust falls with air density (the electric propulsion of the ultra model): at a 4,000 m
airfield a go-around climbs at the rate the energy balance with the lapsed thrust predicts."""

import math

import numpy as np
import pytest

from sitl.sim.closed_loop import fly
from sitl.sim.flight import FlightModel
from sitl.world.setup import prepare

T_STATIC_N = 2 * 450.0  # two motors, sea level
V_PITCH_M_S = 60.0


def _full_thrust_n(sigma: float, v_true: float) -> float:
    return T_STATIC_N * sigma * max(0.0, 1.0 - v_true / V_PITCH_M_S)


def test_thrust_scales_with_density_at_equal_true_airspeed():
    out = {}
    for elev in (0.0, 4000.0):
        fm = FlightModel()
        fm.initialise_airborne(45.0, 7.0, elev + 300.0, elev, 0.0, 22.0, 0.0, 0.5, seed=1)
        f = fm.fdm
        f["fcs/throttle-cmd-norm"] = 1.0  # full throttle, read once the motor lag has settled
        for _ in range(360):
            fm.fdm.run()
        out[elev] = (f["atmosphere/sigma"], f["velocities/vt-fps"] * 0.3048, f["propulsion/thrust-per-motor-n"] * 2)
    for sigma, vt, thrust in out.values():
        assert thrust == pytest.approx(_full_thrust_n(sigma, vt), rel=0.02)
    assert out[4000.0][0] == pytest.approx(0.648, abs=0.005)  # ISA density ratio at 4,300 m (300 m up)


def test_go_around_at_4000_m_climbs_as_the_lapse_predicts(tmp_path, data_dir):
    sc = tmp_path / "high.yaml"
    sc.write_text(
        "name: high-field\n"
        "runway_geometry: {name: HIGH, threshold_lat_deg: 45.0, threshold_lon_deg: 7.0, elevation_m: 4000.0,"
        " heading_deg: 90.0, length_m: 2000.0, width_m: 45.0}\n"
        "approach: {glideslope_deg: 6.0, go_around_at_height_m: 30.0, start_distance_m: 1500}\n"
    )
    out = fly(prepare(sc))
    assert out.result.to_dict()["outcome"] == "go-around"
    tr = {k: np.asarray(v) for k, v in out.record.trajectory.items() if k != "phase"}
    phase = np.asarray(out.record.trajectory["phase"])
    steady = (phase == "go-around") & (tr["height_m"] > 60.0) & (tr["height_m"] < 100.0)
    assert steady.sum() > 50  # ten seconds of steady full-power climb at 10 Hz
    assert np.all(tr["throttle"][steady] == 1.0)
    climb = float(tr["climb_rate_m_s"][steady].mean())
    cas = float(tr["airspeed_m_s"][steady].mean())
    flap = float(tr["flap"][steady].mean())
    # The prediction: trim level flight at this airspeed and flap at this altitude for the drag,
    # then the excess thrust at full power lifts the weight at (T - D) V / W.
    fm = FlightModel()
    trim = fm.initialise_airborne(45.0, 7.0, 4080.0, 4000.0, 90.0, cas, 0.0, flap, seed=1)
    assert trim.converged
    f = fm.fdm
    sigma, vt = f["atmosphere/sigma"], f["velocities/vt-fps"] * 0.3048
    weight = f["inertia/weight-lbs"] * 4.44822
    drag = _full_thrust_n(sigma, vt) * trim.throttle
    predicted = (_full_thrust_n(sigma, vt) - drag) * vt / weight
    without_lapse = (_full_thrust_n(1.0, vt) - drag) * vt / weight
    assert climb == pytest.approx(predicted, rel=0.1)
    assert without_lapse > 1.8 * predicted  # the lapse is what holds it back, not the speed
    assert math.isfinite(climb) and climb < 3.0
