"""One LARD label row (deel-ai/LARD) from a camera pose and the frame's ground truth.

Units follow LARD's export: slant and along-track distances in nautical miles, height above the
runway in feet, angles in degrees, corners A-D in pixels (sorted by y, then x). LARD's attitude
columns use a graphics convention (yaw 0 = south, pitch 90 = level); this module writes the
camera attitude in that convention: yaw = heading - 180 (wrapped to ±180), pitch = 90 + pitch,
roll = -roll (counter-clockwise positive).
"""

from __future__ import annotations

import math

import numpy as np

from scenes.truth import CORNER_NAMES, RunwayTruth
from scenes.types import CameraIntrinsics, CameraPose

M_PER_NM = 1852.0
FT_PER_M = 3.28084


def camera_attitude_deg(pose: CameraPose) -> tuple[float, float, float]:
    """(heading, pitch, roll) of the optical axis in aviation terms (deg; pitch up, roll right)."""
    fwd, down = pose.R[:, 2], pose.R[:, 1]
    heading = math.degrees(math.atan2(fwd[0], fwd[1])) % 360.0
    pitch = math.degrees(math.asin(float(np.clip(fwd[2], -1, 1))))
    # roll: the rotation about the optical axis that takes the vertical plane through it to the
    # camera's up axis (-down); measured in the image plane, so it is the Euler roll at any pitch
    right_level = np.cross(fwd, [0.0, 0.0, 1.0])
    n = np.linalg.norm(right_level)
    if n < 1e-9:
        return heading, pitch, 0.0
    right_level /= n
    up_in_plane = np.cross(right_level, fwd)
    roll = math.degrees(math.atan2(float(-down @ right_level), float(-down @ up_in_plane)))
    return heading, pitch, roll


def lard_row(
    image: str,
    airport: str,
    runway: str,
    pose: CameraPose,
    intr: CameraIntrinsics,
    truth: RunwayTruth,
    time_to_landing_s: float | None = None,
) -> dict[str, object]:
    """The LARD columns for one frame, as a plain dict ready for a CSV writer."""
    heading, pitch, roll = camera_attitude_deg(pose)
    row: dict[str, object] = {
        "image": image,
        "height": intr.height,
        "width": intr.width,
        "type": "synthetic",
        "original_dataset": "runway-sitl",
        "airport": airport,
        "runway": runway,
        "time_to_landing": time_to_landing_s,
        "slant_distance": round(truth.slant_distance_m / M_PER_NM, 4),
        "along_track_distance": round(truth.along_track_distance_m / M_PER_NM, 4),
        "height_above_runway": round(truth.height_above_threshold_m * FT_PER_M, 2),
        "lateral_path_angle": round(truth.lateral_path_angle_deg, 3),
        "vertical_path_angle": round(truth.vertical_path_angle_deg, 3),
        "yaw": round((heading - 180.0 + 180.0) % 360.0 - 180.0, 3),
        "pitch": round(90.0 + pitch, 3),
        "roll": round(-roll, 3),
        "watermark_height": 0,
    }
    for name, (u, v) in zip(CORNER_NAMES, truth.corners_px, strict=True):
        row[f"x_{name}"] = float(u)
        row[f"y_{name}"] = float(v)
    return row
