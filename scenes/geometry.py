"""Camera geometry: projection, poses, and the OpenCV ↔ OpenGL bridge.

One projection model is used everywhere: the renderer's clip matrix is built from the same
K as ``project_points``, with OpenCV's pixel-centre convention (pixel (0, 0) is centred at
u = v = 0), so the rendered pixels and the ground truth agree to a fraction of a pixel.
"""

from __future__ import annotations

import math

import numpy as np

from scenes import lens
from scenes.types import CameraIntrinsics, CameraPose, RunwayGeometry

NEAR_M = 1.0
FAR_M = 250_000.0


def gl_projection(intr: CameraIntrinsics, near_m: float = NEAR_M, far_m: float = FAR_M) -> np.ndarray:
    """(4, 4) clip-from-camera for OpenCV camera coordinates (x right, y down, z forward).

    Rows are flipped so that GL row 0 is the top image row: a readback then gives the image in
    OpenCV order with no copy.  x_ndc = 2(u + 0.5)/W - 1, y_ndc = 2(v + 0.5)/H - 1.
    """
    w, h = intr.width, intr.height
    p = np.zeros((4, 4))
    p[0, 0] = 2 * intr.fx / w
    p[0, 2] = 2 * (intr.cx + 0.5) / w - 1
    p[1, 1] = 2 * intr.fy / h
    p[1, 2] = 2 * (intr.cy + 0.5) / h - 1
    p[2, 2] = (far_m + near_m) / (far_m - near_m)
    p[2, 3] = -2 * far_m * near_m / (far_m - near_m)
    p[3, 2] = 1.0
    return p


def camera_from_world(pose: CameraPose) -> np.ndarray:
    """(4, 4) rigid transform ENU → camera."""
    m = np.eye(4)
    m[:3, :3] = pose.R.T
    m[:3, 3] = -pose.R.T @ pose.position
    return m


def world_to_camera(points_enu: np.ndarray, pose: CameraPose) -> np.ndarray:
    """(..., 3) ENU points → (..., 3) camera coordinates."""
    p = np.asarray(points_enu, dtype=np.float64)
    return (p - pose.position) @ pose.R


def distort_normalised(xy: np.ndarray, k1: float, k2: float) -> np.ndarray:
    """(..., 2) normalised pinhole coordinates → distorted (OpenCV radial model)."""
    r2 = np.sum(xy * xy, axis=-1, keepdims=True)
    return xy * (1 + k1 * r2 + k2 * r2 * r2)


def project_points(points_enu: np.ndarray, pose: CameraPose, intr: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Project (N, 3) ENU points → (N, 2) pixels (u right, v down) and (N,) camera depth z.

    Points behind the camera (z <= 0) get NaN pixels. The lens model (``scenes.lens``) is applied.
    """
    pts = np.asarray(points_enu, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_enu must have shape (N, 3), got {pts.shape}")
    cam = world_to_camera(pts, pose)
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = cam[:, :2] / z[:, None]
    xy[z <= 0] = np.nan
    if intr.distorted:
        xy = lens.distort(xy, intr.model, intr.lens_coeffs)
    uv = np.column_stack([intr.fx * xy[:, 0] + intr.cx, intr.fy * xy[:, 1] + intr.cy])
    return uv, z


def rotation_from_ypr(heading_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """(3, 3) ENU-from-body for an aircraft attitude (body x forward, y right, z down).

    heading clockwise from true north, pitch nose-up positive, roll right-wing-down positive.
    """
    h, p, r = (math.radians(v) for v in (heading_deg, pitch_deg, roll_deg))
    # NED-from-body (aerospace Z-Y-X), then ENU-from-NED.
    ch, sh, cp, sp, cr, sr = math.cos(h), math.sin(h), math.cos(p), math.sin(p), math.cos(r), math.sin(r)
    ned_from_body = np.array(
        [
            [cp * ch, sr * sp * ch - cr * sh, cr * sp * ch + sr * sh],
            [cp * sh, sr * sp * sh + cr * ch, cr * sp * sh - sr * ch],
            [-sp, sr * cp, cr * cp],
        ]
    )
    enu_from_ned = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    return enu_from_ned @ ned_from_body


# Camera axes in the body frame of a forward-looking camera: cam x = body y (right),
# cam y = body z (down), cam z = body x (forward).
_BODY_FROM_FORWARD_CAM = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0.0]])


def camera_pose_from_aircraft(
    position_enu_m: np.ndarray,
    heading_deg: float,
    pitch_deg: float,
    roll_deg: float,
    mount_pitch_deg: float = 0.0,
    mount_offset_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> CameraPose:
    """Aircraft pose × camera mount → camera pose.

    ``mount_pitch_deg`` tilts the camera down (positive) from the body x axis; the offset is in
    body axes (forward, right, down) from the aircraft reference point.
    """
    enu_from_body = rotation_from_ypr(heading_deg, pitch_deg, roll_deg)
    t = math.radians(mount_pitch_deg)
    # rotate about body y (right): positive = nose of the camera down
    tilt = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
    rot = enu_from_body @ tilt.T @ _BODY_FROM_FORWARD_CAM
    pos = np.asarray(position_enu_m, dtype=np.float64) + enu_from_body @ np.asarray(mount_offset_body_m)
    return CameraPose.from_arrays(pos, rot)


def approach_pose(
    runway: RunwayGeometry,
    distance_m: float,
    glide_deg: float = 3.0,
    lateral_m: float = 0.0,
    pitch_deg: float | None = None,
    yaw_offset_deg: float = 0.0,
    roll_deg: float = 0.0,
    aim_along_m: float | None = None,
) -> CameraPose:
    """A camera on the approach path ``distance_m`` before the threshold, looking along it.

    The height is distance·tan(glide) above the aiming point's line (aimed at ``aim_along_m``
    beyond the threshold, default 300 m is typical; 0 puts the path through the threshold).
    The default pitch looks down the glide path (the camera points at the aiming point).
    """
    aim = 0.0 if aim_along_m is None else aim_along_m
    height = (distance_m + aim) * math.tan(math.radians(glide_deg))
    pos = runway.to_enu(np.array(-distance_m), np.array(lateral_m)) + np.array([0, 0, height])
    pitch = -glide_deg if pitch_deg is None else pitch_deg
    return camera_pose_from_aircraft(pos, runway.heading_deg + yaw_offset_deg, pitch, roll_deg)
