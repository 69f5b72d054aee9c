"""Lens models on normalised camera coordinates (x/z, y/z), the conventions of OpenCV.

* ``"pinhole"``: the identity.
* ``"brown"``: Brown–Conrady as ``cv2.projectPoints`` has it, coefficients (k1, k2, p1, p2, k3):
  radial ``1 + k1 r² + k2 r⁴ + k3 r⁶`` and the two tangential terms.
* ``"fisheye"``: Kannala–Brandt as ``cv2.fisheye`` has it, coefficients (k1, k2, k3, k4): a ray at
  θ from the axis lands at radius θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸); all zero is the
  equidistant fisheye r = f θ.

``vision.lens`` implements the same models with OpenCV on the onboard side; the two agree (tested),
so a rendered frame and the vision's undistortion use one lens. Pure numpy, vectorised.
"""

from __future__ import annotations

import numpy as np

LENS_MODELS: tuple[str, ...] = ("pinhole", "brown", "fisheye")


def distort(xy: np.ndarray, model: str, coeffs: tuple[float, ...]) -> np.ndarray:
    """(..., 2) pinhole normalised coordinates → distorted normalised coordinates.

    ``coeffs``: (k1, k2, p1, p2, k3) for brown, (k1, k2, k3, k4) for fisheye, ignored for pinhole.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if model == "pinhole":
        return xy.copy()
    x, y = xy[..., 0], xy[..., 1]
    if model == "brown":
        k1, k2, p1, p2, k3 = coeffs
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)
    if model == "fisheye":
        r = np.hypot(x, y)
        theta = np.arctan(r)
        theta_d = fisheye_theta_d(theta, coeffs)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(r > 1e-12, theta_d / np.where(r > 1e-12, r, 1.0), 1.0)
        return xy * scale[..., None]
    raise ValueError(f"lens model must be one of {', '.join(LENS_MODELS)}, got {model!r}")


def fisheye_theta_d(theta: np.ndarray, coeffs: tuple[float, ...]) -> np.ndarray:
    """Kannala–Brandt: the distorted radius (normalised) of a ray at ``theta`` radians off the axis."""
    k1, k2, k3, k4 = coeffs
    t2 = theta * theta
    return theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))


def fisheye_theta(theta_d: np.ndarray, coeffs: tuple[float, ...], iterations: int = 30) -> np.ndarray:
    """The inverse of :func:`fisheye_theta_d` by Newton's method (monotonic lenses)."""
    k1, k2, k3, k4 = coeffs
    td = np.asarray(theta_d, dtype=np.float64)
    theta = td.copy()
    for _ in range(iterations):
        t2 = theta * theta
        f = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - td
        df = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        theta = theta - f / np.where(np.abs(df) > 1e-12, df, 1e-12)
    return theta


def undistort(xy: np.ndarray, model: str, coeffs: tuple[float, ...], iterations: int = 25) -> np.ndarray:
    """(..., 2) distorted normalised coordinates → pinhole ones (the inverse of :func:`distort`).

    Brown: OpenCV's fixed-point iteration (radial k1, k2 alone: the renderer's historical loop,
    kept operation for operation so undistorted canvases keep their bytes). Fisheye: Newton on θ;
    rays at or beyond 90° from the axis have no pinhole image and come back NaN.
    """
    xd = np.asarray(xy, dtype=np.float64)
    if model == "pinhole":
        return xd.copy()
    if model == "brown":
        k1, k2, p1, p2, k3 = coeffs
        xu = np.array(xd, dtype=np.float64)
        if p1 == 0.0 and p2 == 0.0 and k3 == 0.0:
            for _ in range(iterations):
                r2 = np.sum(xu * xu, axis=-1, keepdims=True)
                xu = xd / (1 + k1 * r2 + k2 * r2 * r2)
            return xu
        for _ in range(iterations):
            x, y = xu[..., 0], xu[..., 1]
            r2 = x * x + y * y
            radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            xu = np.stack([(xd[..., 0] - dx) / radial, (xd[..., 1] - dy) / radial], axis=-1)
        return xu
    if model == "fisheye":
        td = np.hypot(xd[..., 0], xd[..., 1])
        theta = fisheye_theta(td, coeffs)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(td > 1e-12, np.tan(theta) / np.where(td > 1e-12, td, 1.0), 1.0)
        scale = np.where((theta >= np.pi / 2) | (theta < 0), np.nan, scale)
        return xd * scale[..., None]
    raise ValueError(f"lens model must be one of {', '.join(LENS_MODELS)}, got {model!r}")
