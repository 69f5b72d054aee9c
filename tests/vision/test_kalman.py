"""Kalman filter on the sidelines: smoothing, one side missing, angle wrap, gating."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vision.kalman import KalmanConfig, SidelineKalman
from vision.types import Line

L0, R0 = Line(300.0, 0.35), Line(420.0, -0.30)


def test_paper_matrices() -> None:
    kf = SidelineKalman().kf
    assert kf.x.shape == (8, 1) and kf.F.shape == (8, 8) and kf.H.shape == (4, 8)
    np.testing.assert_allclose(np.diag(kf.Q), [0.25, 0.5, 0.5, 1.0] * 2)
    np.testing.assert_allclose(kf.R, 0.9 * np.eye(4))
    np.testing.assert_allclose(kf.F[:2, :2], [[1, 1], [0, 1]])  # constant velocity, dt = 1 frame
    assert kf.H[0, 0] == kf.H[1, 2] == kf.H[2, 4] == kf.H[3, 6] == 1 and kf.H.sum() == 4


def test_smooths_measurement_noise() -> None:
    rng = np.random.default_rng(0)
    k = SidelineKalman()
    sigma_r, sigma_t = 2.0, math.radians(1.0)
    raw, filt = [], []
    for i in range(200):
        k.predict()
        ml = Line(L0.r + rng.normal(0, sigma_r), L0.theta + rng.normal(0, sigma_t))
        mr = Line(R0.r + rng.normal(0, sigma_r), R0.theta + rng.normal(0, sigma_t))
        k.update(ml, mr)
        if i >= 20:
            raw.append([ml.r - L0.r, ml.theta - L0.theta])
            filt.append([k.left.r - L0.r, k.left.theta - L0.theta])
    raw_sd, filt_sd = np.std(raw, axis=0), np.std(filt, axis=0)
    assert np.all(filt_sd < 0.85 * raw_sd), (raw_sd, filt_sd)
    assert abs(np.mean(filt, axis=0)[0]) < 0.5  # unbiased


def test_follows_a_moving_line_with_constant_velocity() -> None:
    k = SidelineKalman()
    for i in range(40):
        k.predict()
        k.update(Line(300.0 + 2.0 * i, 0.35 + 0.002 * i), Line(420.0 - 1.0 * i, -0.30))
    assert k.kf.x[1, 0] == pytest.approx(2.0, abs=0.05) and k.kf.x[5, 0] == pytest.approx(-1.0, abs=0.05)
    pred_l, _ = k.predict()
    assert pred_l.r == pytest.approx(300.0 + 2.0 * 40, abs=0.2)


def test_one_side_missing_updates_the_other_and_predicts_the_missing() -> None:
    k = SidelineKalman()
    for _ in range(10):
        k.predict()
        k.update(L0, R0)
    p_right_before = k.kf.P[4, 4]
    for _ in range(5):  # the right sideline leaves the RoI (or is hidden) for 5 frames
        k.predict()
        acc = k.update(Line(L0.r + 5.0, L0.theta), None)
        assert acc == (True, False)
    assert k.left.r > L0.r + 3.0  # the left side moved to its new measurements
    assert k.right.r == pytest.approx(R0.r, abs=0.5)  # the right side coasted on its prediction
    assert k.kf.P[4, 4] > p_right_before  # ... and became less certain
    k.predict()
    k.update(None, R0)
    assert k.right is not None


def test_sides_initialise_independently() -> None:
    k = SidelineKalman()
    assert k.predict() == (None, None)
    k.update(None, R0)
    assert k.left is None and k.right.r == pytest.approx(R0.r)
    k.predict()
    k.update(L0, R0)
    assert k.left.r == pytest.approx(L0.r) and k.initialised == [True, True]


def test_angle_wrap_equivalent_representations_agree() -> None:
    """(r, theta) and (-r, theta + pi) are the same line and must give the same filter state."""
    a, b = SidelineKalman(), SidelineKalman()
    rng = np.random.default_rng(1)
    for i in range(30):
        a.predict()
        b.predict()
        th = 0.02 * math.sin(i / 3) + (math.pi / 2 - 0.01 if i > 0 else math.pi / 2 - 0.02)  # near the wrap
        ml = Line.canonical(250.0 + rng.normal(0, 1), th)
        raw = Line(-ml.r, ml.theta + math.pi)  # OpenCV-style non-canonical representation
        a.update(ml, R0)
        b.update(raw, R0)
        for k in (a, b):
            assert -math.pi / 2 <= k.left.theta < math.pi / 2
        np.testing.assert_allclose(a.kf.x, b.kf.x, atol=1e-9)
    # near the wrap the canonical theta jumps between ~+pi/2 and ~-pi/2: the state must not
    # average them to 0 (a horizontal line turned vertical)
    assert abs(abs(a.left.theta) - math.pi / 2) < 0.1


def test_gate_rejects_outliers_and_resets_after_persistent_ones() -> None:
    k = SidelineKalman(KalmanConfig(gate_px=20.0, gate_deg=5.0, reset_after=3))
    for _ in range(10):
        k.predict()
        k.update(L0, R0)
    k.predict()
    assert k.update(Line(L0.r + 80.0, L0.theta), R0) == (False, True)  # a centreline dash, say
    assert k.left.r == pytest.approx(L0.r, abs=1.0)
    for _ in range(2):
        k.predict()
        k.update(Line(L0.r + 80.0, L0.theta), R0)
    assert k.left.r == pytest.approx(L0.r + 80.0)  # three in a row: the world moved, re-initialised


def test_the_gate_narrows_to_the_predicted_runways_width() -> None:
    # a far runway: sidelines ~20 px apart on the near row; a line 15 px off passes the fixed 40 px
    # gate but is most of a runway width away, so the width gate (0.5 x 20 px) refuses it
    left, right = Line.canonical(290.0, 0.02), Line.canonical(310.0, -0.02)
    k = SidelineKalman(KalmanConfig(gate_width_frac=0.5, gate_min_px=6.0))
    for _ in range(5):
        k.predict()
        k.update(left, right)
    k.predict()
    row = 200.0
    w = abs(k.right.u_at(row) - k.left.u_at(row))
    assert k.width_gate(row) == pytest.approx(0.5 * w)
    off = Line(k.left.r - 15.0, k.left.theta)
    assert k.update(off, right, k.width_gate(row)) == (False, True)
    assert k.update(off, right) == (True, True)  # the fixed gate alone takes it
    # never narrower than gate_min_px, never wider than gate_px, and off without both sides
    assert SidelineKalman(KalmanConfig(gate_width_frac=0.01)).width_gate(row) is None
    k2 = SidelineKalman(KalmanConfig(gate_width_frac=0.01, gate_min_px=6.0))
    k2.predict()
    k2.update(left, right)
    k2.predict()
    assert k2.width_gate(row) == 6.0
    k3 = SidelineKalman(KalmanConfig(gate_width_frac=None))
    k3.predict()
    k3.update(left, right)
    k3.predict()
    assert k3.width_gate(row) is None
    wide = SidelineKalman(KalmanConfig(gate_px=40.0, gate_width_frac=0.5))
    wide.predict()
    wide.update(Line.canonical(100.0, 0.3), Line.canonical(500.0, -0.3))
    wide.predict()
    assert wide.width_gate(row) > 40.0
    assert wide.update(Line.canonical(150.0, 0.3), None, wide.width_gate(row)) == (False, False)  # 40 px still holds


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="gate_width_frac must be None or > 0"):
        KalmanConfig(gate_width_frac=0.0)
    with pytest.raises(ValueError, match="gate_min_px must be finite and >= 0"):
        KalmanConfig(gate_min_px=-1.0)
    with pytest.raises(ValueError, match="r_side must be > 0"):
        KalmanConfig(r_side=(0.0, 0.9))
    with pytest.raises(ValueError, match="q_side"):
        KalmanConfig(q_side=(-1.0, 0.5, 0.5, 1.0))
