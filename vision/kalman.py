"""Kalman filter on the two sidelines (filterpy), as in the paper.

State ``x = [r_L, dr_L, theta_L, dtheta_L, r_R, dr_R, theta_R, dtheta_R]`` (px, px/frame, rad,
rad/frame), constant velocity with a unit time step (one frame), measurement ``z = [r_L, theta_L,
r_R, theta_R]``; ``Q = diag(Q_L, Q_R)``, ``Q_L = Q_R = diag(0.25, 0.5, 0.5, 1)``, ``R = 0.9 I``: the
paper's values. The two sides are decoupled, so the gains depend only on the ratios of Q to R
within each (r, theta) block, not on their units.

* Predict every frame (:meth:`SidelineKalman.predict`), update with what was measured
  (:meth:`update`): with one side missing the update uses the reduced ``H`` (rows of that side only).
* Angle wrap: a line ``(r, theta)`` is also ``(-r, theta +- pi)``. A measurement is turned into the
  representation nearest the prediction before the innovation is formed, and the state is put
  back into canonical form (theta in [-pi/2, pi/2)) after each step, flipping ``r`` and ``dr``.
* A side is initialised from its first measurement (velocities zero, ``p0_side`` covariance).
* Gate: a measurement further than ``gate_px`` (at the prediction's angle) or ``gate_deg`` from
  the prediction is rejected as an outlier; after ``reset_after`` rejections in a row the side is
  re-initialised from the measurement (the prediction, not the world, was wrong). With
  ``gate_width_frac`` (off by default), the caller may narrow the distance gate to that fraction of
  the predicted runway's width (:meth:`SidelineKalman.width_gate`, never under ``gate_min_px``):
  40 px is two runway widths at 1.4 km, where a tracker that slid off the runway hands over a box in
  which lines 17-50 px away are measured and were accepted.
* Coasting: ``misses[side]`` counts the frames since the side's last accepted measurement. The
  constant-velocity model is only trusted for one frame without a measurement: from the second
  unmeasured frame on, the side's velocities are multiplied by ``coast_damping`` per frame (so the
  total drift is bounded by ``v / (1 - coast_damping)``), and the predicted angle may not leave
  ``+-theta_bound_deg`` (the near-vertical rule: no sideline is measured beyond it; a line last
  measured beyond it is only damped); a clamped angle stops. After ``drop_after``
  unmeasured frames the side is forgotten (``left``/``right`` None) and the next measurement
  initialises it afresh: an hours-old prediction is not a prior worth gating on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from filterpy.kalman import update as kf_update

from vision.types import Line

__all__ = ["KalmanConfig", "SidelineKalman"]


@dataclass(frozen=True)
class KalmanConfig:
    q_side: tuple[float, float, float, float] = (0.25, 0.5, 0.5, 1.0)  # r, dr, theta, dtheta
    r_side: tuple[float, float] = (0.9, 0.9)  # r, theta
    p0_side: tuple[float, float, float, float] = (4.0, 4.0, 0.01, 0.001)
    gate_px: float | None = 40.0
    gate_deg: float | None = 8.0
    # Off by default: measured 2026-12-18 (docs/vision-real-world.md, "A gate the width of a far
    # runway"), 0.5 lifted the realistic camera in paper-tables-robust (F1 Canny 0.802 -> 0.816, SF
    # 0.754 -> 0.800) but cost the forest's clear class 0.004 there (past the threshold) and its
    # realistic-camera class in paper-tables 0.010.
    gate_width_frac: float | None = None  # the distance gate at most this x the predicted width (width_gate)
    gate_min_px: float = 6.0  # ... and never narrower than this
    reset_after: int = 3
    coast_damping: float = 0.5  # velocity multiplier per unmeasured frame after the first
    theta_bound_deg: float | None = 45.0  # coasting never takes |theta| beyond this
    drop_after: int | None = 10  # unmeasured frames before a side is forgotten

    def __post_init__(self) -> None:
        for name in ("q_side", "r_side", "p0_side"):
            v = getattr(self, name)
            if not all(math.isfinite(x) and x >= 0 for x in v):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if min(self.r_side) <= 0:
            raise ValueError(f"r_side must be > 0, got {self.r_side}")
        if not 0 <= self.coast_damping <= 1:
            raise ValueError(f"coast_damping must be in [0, 1], got {self.coast_damping}")
        if self.theta_bound_deg is not None and not 0 < self.theta_bound_deg <= 90:
            raise ValueError(f"theta_bound_deg must be None or in (0, 90], got {self.theta_bound_deg}")
        if self.gate_width_frac is not None and not (math.isfinite(self.gate_width_frac) and self.gate_width_frac > 0):
            raise ValueError(f"gate_width_frac must be None or > 0, got {self.gate_width_frac}")
        if not (math.isfinite(self.gate_min_px) and self.gate_min_px >= 0):
            raise ValueError(f"gate_min_px must be finite and >= 0, got {self.gate_min_px}")
        if self.drop_after is not None and self.drop_after < 1:
            raise ValueError(f"drop_after must be None or >= 1, got {self.drop_after}")


def _nearest_repr(r: float, theta: float, theta_ref: float) -> tuple[float, float]:
    """The representation (r, theta) or (-r, theta + k pi) whose theta is nearest ``theta_ref``."""
    k = round((theta_ref - theta) / math.pi)
    return (-r if k % 2 else r), theta + k * math.pi


class SidelineKalman:
    """Constant-velocity Kalman filter on the left and right sidelines."""

    def __init__(self, config: KalmanConfig | None = None) -> None:
        self.config = config or KalmanConfig()
        c = self.config
        kf = KalmanFilter(dim_x=8, dim_z=4)
        block = np.array([[1.0, 1.0], [0.0, 1.0]])
        kf.F = np.kron(np.eye(4), block)
        kf.Q = np.diag(list(c.q_side) * 2)
        kf.R = np.diag(list(c.r_side) * 2)
        kf.H = np.zeros((4, 8))
        for row, col in enumerate((0, 2, 4, 6)):
            kf.H[row, col] = 1.0
        self.kf = kf
        self.initialised = [False, False]
        self._rejected = [0, 0]
        self.misses = [0, 0]
        self._theta_meas = [0.0, 0.0]
        self.reset()

    def reset(self) -> None:
        self.kf.x = np.zeros((8, 1))
        self.kf.P = np.diag(list(self.config.p0_side) * 2)
        self.initialised = [False, False]
        self._rejected = [0, 0]
        self.misses = [0, 0]  # frames since the last accepted measurement, per side
        self._theta_meas = [0.0, 0.0]  # theta after the last accepted measurement

    def _line(self, side: int) -> Line | None:
        if not self.initialised[side]:
            return None
        o = 4 * side
        return Line(float(self.kf.x[o, 0]), float(self.kf.x[o + 2, 0]))

    @property
    def left(self) -> Line | None:
        return self._line(0)

    @property
    def right(self) -> Line | None:
        return self._line(1)

    def _canonicalise(self) -> None:
        """Keep each side's theta in [-pi/2, pi/2): (r, dr, th, dth) -> (-r, -dr, th -+ pi, dth)."""
        for side in (0, 1):
            o = 4 * side
            th = float(self.kf.x[o + 2, 0])
            k = math.floor((th + math.pi / 2) / math.pi)
            if k == 0:
                continue
            self.kf.x[o + 2, 0] = th - k * math.pi
            if k % 2:
                J = np.eye(8)
                J[o, o] = J[o + 1, o + 1] = -1.0
                self.kf.x = J @ self.kf.x
                self.kf.P = J @ self.kf.P @ J

    def predict(self) -> tuple[Line | None, Line | None]:
        """Advance one frame; the predicted (left, right) lines (None for a side never measured, or
        forgotten after ``drop_after`` unmeasured frames)."""
        c = self.config
        for side in (0, 1):
            if not self.initialised[side]:
                continue
            if c.drop_after is not None and self.misses[side] >= c.drop_after:
                self._forget(side)
            elif self.misses[side] >= 1 and c.coast_damping < 1:
                o = 4 * side
                J = np.eye(8)
                J[o + 1, o + 1] = J[o + 3, o + 3] = c.coast_damping
                self.kf.x = J @ self.kf.x
                self.kf.P = J @ self.kf.P @ J
        self.kf.predict()
        for side in (0, 1):
            if self.initialised[side]:
                self.misses[side] += 1
                self._bound_theta(side)
        self._canonicalise()
        return self.left, self.right

    def _bound_theta(self, side: int) -> None:
        """Keep a predicted angle within the bound; a side last measured beyond it (not a
        near-vertical line at all) is left to the damping."""
        if self.config.theta_bound_deg is None:
            return
        lim = math.radians(self.config.theta_bound_deg)
        if abs(self._theta_meas[side]) > lim:
            return
        o = 4 * side
        th = float(self.kf.x[o + 2, 0])
        if abs(th) > lim:
            self.kf.x[o + 2, 0] = math.copysign(lim, th)
            self.kf.x[o + 3, 0] = 0.0

    def _forget(self, side: int) -> None:
        o = 4 * side
        self.kf.x[o:o + 4, 0] = 0.0
        P = self.kf.P
        P[o:o + 4, :] = 0.0
        P[:, o:o + 4] = 0.0
        P[o:o + 4, o:o + 4] = np.diag(self.config.p0_side)
        self.initialised[side] = False
        self._rejected[side] = 0
        self.misses[side] = 0

    def _initialise(self, side: int, r: float, theta: float) -> None:
        o = 4 * side
        self.kf.x[o:o + 4, 0] = [r, 0.0, theta, 0.0]
        P = self.kf.P
        P[o:o + 4, :] = 0.0
        P[:, o:o + 4] = 0.0
        P[o:o + 4, o:o + 4] = np.diag(self.config.p0_side)
        self.initialised[side] = True
        self._rejected[side] = 0
        self.misses[side] = 0
        self._theta_meas[side] = theta

    def width_gate(self, row_v: float) -> float | None:
        """The distance gate (px) scaled to the runway: ``gate_width_frac`` of the predicted sidelines'
        separation on image row ``row_v`` (the RoI's near edge), at least ``gate_min_px``; None (the
        fixed ``gate_px`` alone) without ``gate_width_frac``, or unless both sides are predicted
        and cross that row apart."""
        c = self.config
        left, right = self.left, self.right
        if c.gate_width_frac is None or left is None or right is None:
            return None
        w = abs(right.u_at(row_v) - left.u_at(row_v))
        if not math.isfinite(w) or w <= 0:
            return None
        return max(c.gate_min_px, c.gate_width_frac * w)

    def _gate(self, side: int, r: float, theta: float, gate_px: float | None = None) -> bool:
        c = self.config
        o = 4 * side
        r_p, th_p = float(self.kf.x[o, 0]), float(self.kf.x[o + 2, 0])
        if c.gate_deg is not None and abs(theta - th_p) > math.radians(c.gate_deg):
            return False
        g = min((x for x in (c.gate_px, gate_px) if x is not None), default=None)  # the narrower of the two
        return g is None or abs(r - r_p) <= g

    def update(self, left: Line | None, right: Line | None, gate_px: float | None = None) -> tuple[bool, bool]:
        """Fold in this frame's measurements (either may be None); which sides were accepted.
        ``gate_px``: this frame's distance gate when narrower than ``gate_px`` of the config (see
        :meth:`width_gate`)."""
        rows: list[int] = []
        z: list[float] = []
        accepted = [False, False]
        for side, m in enumerate((left, right)):
            if m is None:
                continue
            m = Line.canonical(m.r, m.theta)
            if not self.initialised[side]:
                self._initialise(side, m.r, m.theta)
                accepted[side] = True
                continue
            r, th = _nearest_repr(m.r, m.theta, float(self.kf.x[4 * side + 2, 0]))
            if not self._gate(side, r, th, gate_px):
                self._rejected[side] += 1
                if self._rejected[side] >= self.config.reset_after:
                    self._initialise(side, m.r, m.theta)
                    accepted[side] = True
                continue
            self._rejected[side] = 0
            rows += [2 * side, 2 * side + 1]
            z += [r, th]
            accepted[side] = True
        if rows:
            H = self.kf.H[rows]
            R = self.kf.R[np.ix_(rows, rows)]
            x, P = kf_update(self.kf.x, self.kf.P, np.array(z).reshape(-1, 1), R, H)
            self.kf.x, self.kf.P = x, (P + P.T) / 2
            self._canonicalise()
        for side in (0, 1):
            if accepted[side]:
                self.misses[side] = 0
                self._theta_meas[side] = float(self.kf.x[4 * side + 2, 0])
        return accepted[0], accepted[1]
