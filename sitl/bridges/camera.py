"""Where the camera is and where it looks: aircraft pose x camera mount -> a pose in the world's
ENU frame, in OpenCV camera axes (x right, y down, z forward), as scenes/ takes it.

The attitude JSBSim reports is relative to the local level at the aircraft, whose tangent plane
is tilted against the threshold's by the Earth's curvature (0.05 deg at 5 km). We rotate between
the two exactly, so the rendered runway and the ground truth agree to the pixel far out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot_stub.geo import enu_rotation
from autopilot_stub.state import AircraftState
from sitl.world.model import World

# NED -> ENU swaps the horizontal axes and flips the vertical.
_ENU_FROM_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])

# Where each mount sits on the ultra, from the centre of gravity in body axes (x forward, y right,
# z down), metres. The nose camera looks over the nose (which it partly sees); the belly camera
# hangs below the fuselage with a clear view.
MOUNT_OFFSETS_M = {"nose": (1.5, 0.0, 0.0), "belly": (0.3, 0.0, 0.35)}


@dataclass(frozen=True)
class Mount:
    kind: str  # "nose" or "belly"
    pitch_deg: float  # boresight above (+) or below (-) the body x axis
    offset_body_m: tuple[float, float, float]


def body_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """(3, 3) rotation taking body-axis (FRD) vectors to local NED (yaw-pitch-roll, z-y-x)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
            [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
            [-sp, sr * cp, cr * cp],
        ]
    )


def camera_to_body(pitch_deg: float) -> np.ndarray:
    """(3, 3) rotation taking OpenCV camera axes to body axes for a camera pitched by pitch_deg
    about the body y axis (negative looks down)."""
    p = math.radians(pitch_deg)
    z = np.array([math.cos(p), 0.0, -math.sin(p)])  # boresight
    x = np.array([0.0, 1.0, 0.0])  # image right = body right
    y = np.cross(z, x)  # image down
    return np.stack([x, y, z], axis=1)


def camera_pose_enu(world: World, s: AircraftState, mount: Mount) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), rotation world_from_camera (3, 3)) in the world's ENU frame."""
    cg = world.enu.to_enu(s.lat_deg, s.lon_deg, s.alt_msl_m)
    # Rotation from the aircraft's local ENU to the threshold's ENU, via ECEF.
    r0 = enu_rotation(world.enu.lat0_deg, world.enu.lon0_deg)
    r1 = enu_rotation(s.lat_deg, s.lon_deg)
    enu0_from_enu1 = r0 @ r1.T
    enu0_from_body = enu0_from_enu1 @ _ENU_FROM_NED @ body_to_ned(s.roll_rad, s.pitch_rad, s.yaw_rad)
    position = cg + enu0_from_body @ np.asarray(mount.offset_body_m, dtype=float)
    rotation = enu0_from_body @ camera_to_body(mount.pitch_deg)
    return position, rotation
