"""Lens models: pixels of the camera's (distorted) image <-> pixels of its ideal pinhole image.

The *undistorted* image of a camera is the pinhole image with the same ``K``: a straight line in
the world is a straight line there, whatever the lens. :class:`vision.types.Intrinsics` carries
the model (``model``) and its coefficients (``dist``):

* ``"pinhole"``: no distortion; every function here is the identity (no OpenCV call at all).
* ``"brown"``: OpenCV's Brown-Conrady model (``k1, k2, p1, p2[, k3[, k4, k5, k6[, ...]]]``),
  ``cv2.undistortPoints`` (with a stopping criterion) / ``cv2.projectPoints``.
* ``"fisheye"``: Kannala-Brandt as OpenCV's ``cv2.fisheye`` has it (``k1..k4``, the radius an odd
  polynomial of the ray's angle from the axis), ``cv2.fisheye.undistortPoints`` /
  ``cv2.fisheye.distortPoints``.

Undistortion is iterative in both models; we ask for more iterations than OpenCV's default
(``cv2.undistortPoints`` stops after 5, which leaves pixels of error at the edge of a wide lens).
"""

from __future__ import annotations

import cv2
import numpy as np

from vision.types import Intrinsics

__all__ = ["distort_points", "normalised", "project_normalised", "undistort_points"]

# Fixed-point iterations for undistortion: stops at 1e-9 (normalised) or after 40 steps.
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)


def _as_pts(uv: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    a = np.asarray(uv, dtype=np.float64)
    if a.shape[-1] != 2:
        raise ValueError(f"points must be (..., 2), got shape {a.shape}")
    return np.ascontiguousarray(a.reshape(-1, 1, 2)), a.shape


def normalised(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """``(..., 2)`` pixels of the camera's image -> normalised pinhole coordinates ``(x/z, y/z)``."""
    pts, shape = _as_pts(uv)
    if pts.shape[0] == 0:
        return pts.reshape(shape)
    if intr.model == "fisheye":
        out = cv2.fisheye.undistortPoints(pts, intr.K, intr.dist, criteria=_CRITERIA)
    elif intr.distorted:
        out = cv2.undistortPoints(pts, intr.K, intr.dist, criteria=_CRITERIA)
    else:
        kinv = np.linalg.inv(intr.K)
        p = pts.reshape(-1, 2)
        h = p @ kinv[:2, :2].T + kinv[:2, 2]
        return h.reshape(shape)
    return out.reshape(shape)


def project_normalised(xy: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """``(..., 2)`` normalised pinhole coordinates -> pixels of the camera's (distorted) image."""
    pts, shape = _as_pts(xy)
    if pts.shape[0] == 0:
        return pts.reshape(shape)
    if intr.model == "fisheye":
        out = cv2.fisheye.distortPoints(pts, intr.K, intr.dist)
    elif intr.distorted:
        xyz = np.concatenate([pts.reshape(-1, 2), np.ones((pts.shape[0], 1))], axis=1)
        out, _ = cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), intr.K, intr.dist)
    else:
        p = pts.reshape(-1, 2)
        return (p @ intr.K[:2, :2].T + intr.K[:2, 2]).reshape(shape)
    return out.reshape(shape)


def undistort_points(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """``(..., 2)`` pixels of the camera's image -> pixels of its undistorted (pinhole, same K) image.
    The identity (a copy) for an undistorted lens."""
    if not intr.distorted:
        return np.array(uv, dtype=np.float64, copy=True)
    xy = normalised(uv, intr)
    return xy @ intr.K[:2, :2].T + intr.K[:2, 2]


def distort_points(uv: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """``(..., 2)`` pixels of the undistorted image -> pixels of the camera's image (the inverse of
    :func:`undistort_points`)."""
    if not intr.distorted:
        return np.array(uv, dtype=np.float64, copy=True)
    a = np.asarray(uv, dtype=np.float64)
    kinv = np.linalg.inv(intr.K)
    xy = a @ kinv[:2, :2].T + kinv[:2, 2]
    return project_normalised(xy, intr)
