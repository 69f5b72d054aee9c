"""Exact ground truth per frame, from the same camera model the renderer uses.

Pure numpy. Pixels are (u right, v down) with pixel centres at integers (OpenCV). The runway
quadrilateral for the corners runs threshold to threshold (the landing threshold and the
opposite one, as runway databases such as LARD's give them); sidelines span the paved length,
which is what the edge of the pavement in the image (and in the id buffer) shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenes.camera import nose_coverage_at
from scenes.geometry import NEAR_M, project_points, world_to_camera
from scenes.types import CameraIntrinsics, CameraModel, CameraPose, RunwayGeometry, SurfaceId

CORNER_NAMES = ("A", "B", "C", "D")


@dataclass(frozen=True)
class RunwayTruth:
    """Ground truth of the landing runway in one frame. Segments are (2, 2) [[u0, v0], [u1, v1]]
    (near end first) or None when no part is in the image."""

    corners_px: np.ndarray  # (4, 2) A, B, C, D: sorted by v, then u; NaN rows behind the camera
    corners_in_front: bool  # all four corners in front of the camera
    left_sideline_px: np.ndarray | None
    right_sideline_px: np.ndarray | None
    centreline_px: np.ndarray | None
    visible_fraction: float  # of the runway area, inside the image
    unoccluded_fraction: float  # inside the image and not behind the airframe
    occluded: bool  # part of the runway that is in the image is hidden by the airframe
    slant_distance_m: float  # camera to the threshold centre
    along_track_distance_m: float  # positive before the threshold
    cross_track_m: float  # positive right of the centreline
    height_above_threshold_m: float
    vertical_path_angle_deg: float
    lateral_path_angle_deg: float
    threshold_azimuth_deg: float  # threshold centre in the camera: right of the optical axis
    threshold_elevation_deg: float  # above the optical axis

    def corners(self) -> dict[str, tuple[float, float]]:
        return {n: (float(u), float(v)) for n, (u, v) in zip(CORNER_NAMES, self.corners_px, strict=True)}


def sort_corners_lard(corners_px: np.ndarray) -> np.ndarray:
    """(4, 2) pixels → (4, 2) in LARD order A, B, C, D: by v (image y), then u (image x)."""
    c = np.asarray(corners_px, dtype=np.float64)
    if c.shape != (4, 2):
        raise ValueError(f"corners_px must have shape (4, 2), got {c.shape}")
    order = np.lexsort((c[:, 0], c[:, 1]))
    return c[order]


def runway_corners_enu(rwy: RunwayGeometry, extent: str = "thresholds") -> np.ndarray:
    """(4, 3) ENU corners: near-left, near-right, far-right, far-left.

    extent "thresholds": landing threshold to the opposite threshold; "paved": the whole pavement.
    """
    if extent == "thresholds":
        s0, s1 = 0.0, rwy.landing_distance_available_m
    elif extent == "paved":
        s0, s1 = -rwy.displaced_threshold_m, rwy.length_m - rwy.displaced_threshold_m
    else:
        raise ValueError(f"extent must be 'thresholds' or 'paved', got {extent!r}")
    h = rwy.width_m / 2
    return rwy.to_enu(np.array([s0, s0, s1, s1]), np.array([-h, h, h, -h]))


def clip_segment_to_image(p0: np.ndarray, p1: np.ndarray, width: int, height: int) -> np.ndarray | None:
    """Liang–Barsky clip of a 2-D segment to the image rectangle (pixel edges, -0.5 .. W-0.5).

    Returns (2, 2) or None when the segment misses the image.
    """
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    d = p1 - p0
    t0, t1 = 0.0, 1.0
    lo, hi = np.array([-0.5, -0.5]), np.array([width - 0.5, height - 0.5])
    for k in range(2):
        for p, q in ((-d[k], p0[k] - lo[k]), (d[k], hi[k] - p0[k])):
            if abs(p) < 1e-12:
                if q < 0:
                    return None
                continue
            t = q / p
            if p < 0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
            if t0 > t1:
                return None
    return np.array([p0 + t0 * d, p0 + t1 * d])


def project_segment(
    a_enu: np.ndarray, b_enu: np.ndarray, pose: CameraPose, intr: CameraIntrinsics
) -> np.ndarray | None:
    """A 3-D segment → its image, clipped to the near plane and then to the image; or None.

    With distortion the image of a line is a curve; the endpoints returned are exact.
    """
    ca, cb = world_to_camera(np.stack([a_enu, b_enu]), pose)
    za, zb = ca[2], cb[2]
    if za < NEAR_M and zb < NEAR_M:
        return None
    a, b = np.asarray(a_enu, np.float64), np.asarray(b_enu, np.float64)
    if za < NEAR_M:
        a = a + (b - a) * (NEAR_M - za) / (zb - za)
    elif zb < NEAR_M:
        b = b + (a - b) * (NEAR_M - zb) / (za - zb)
    if intr.distorted:
        # clip on a dense polyline so the clipped ends stay on the curved image of the line
        pts = a + np.linspace(0, 1, 257)[:, None] * (b - a)
        uv, _ = project_points(pts, pose, intr)
        inside = (
            (uv[:, 0] >= -0.5) & (uv[:, 0] <= intr.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= intr.height - 0.5)
        )
        if not inside.any():
            return None
        idx = np.flatnonzero(inside)
        return np.array([uv[idx[0]], uv[idx[-1]]])
    uv, _ = project_points(np.stack([a, b]), pose, intr)
    return clip_segment_to_image(uv[0], uv[1], intr.width, intr.height)


def _surface_samples(rwy: RunwayGeometry, n_along: int = 240, n_across: int = 9) -> np.ndarray:
    """(n_along·n_across, 3) points at the centres of a regular grid over the runway area."""
    s = (np.arange(n_along) + 0.5) / n_along * rwy.landing_distance_available_m
    t = ((np.arange(n_across) + 0.5) / n_across - 0.5) * rwy.width_m
    ss, tt = np.meshgrid(s, t, indexing="ij")
    return rwy.to_enu(ss.ravel(), tt.ravel())


def runway_truth(
    rwy: RunwayGeometry, pose: CameraPose, intr: CameraIntrinsics, model: CameraModel | None = None
) -> RunwayTruth:
    """Ground truth of ``rwy`` seen by the camera (``model`` gives the mount's occlusion)."""
    if not isinstance(rwy, RunwayGeometry) or not isinstance(pose, CameraPose):
        raise TypeError("runway_truth needs a RunwayGeometry and a CameraPose")
    model = CameraModel() if model is None else model
    corners = runway_corners_enu(rwy, "thresholds")
    uv, z = project_points(corners, pose, intr)
    in_front = bool(np.all(z > 0))
    h = rwy.width_m / 2
    s0, s1 = -rwy.displaced_threshold_m, rwy.length_m - rwy.displaced_threshold_m

    def side(t: float) -> np.ndarray | None:
        a, b = rwy.to_enu(np.array(s0), np.array(t)), rwy.to_enu(np.array(s1), np.array(t))
        return project_segment(a, b, pose, intr)

    samples = _surface_samples(rwy)
    suv, sz = project_points(samples, pose, intr)
    with np.errstate(invalid="ignore"):
        inside = (
            (sz > NEAR_M)
            & (suv[:, 0] >= -0.5)
            & (suv[:, 0] <= intr.width - 0.5)
            & (suv[:, 1] >= -0.5)
            & (suv[:, 1] <= intr.height - 0.5)
        )
    hidden = np.zeros_like(inside)
    if model.mount == "nose" and inside.any():
        hidden[inside] = nose_coverage_at(suv[inside], intr, model.nose_top_deg) >= 0.5
    thr = np.asarray(rwy.threshold_enu_m, dtype=np.float64)
    rel = pose.position - thr
    along = -float(rel @ rwy.axis_enu)
    cross = float(rel @ rwy.right_enu)
    height = float(rel[2])
    cam_thr = world_to_camera(thr[None], pose)[0]
    return RunwayTruth(
        corners_px=sort_corners_lard(uv) if in_front else uv,
        corners_in_front=in_front,
        left_sideline_px=side(-h),
        right_sideline_px=side(h),
        centreline_px=project_segment(
            rwy.to_enu(np.array(0.0), np.array(0.0)),
            rwy.to_enu(np.array(rwy.landing_distance_available_m), np.array(0.0)),
            pose,
            intr,
        ),
        visible_fraction=float(inside.mean()),
        unoccluded_fraction=float((inside & ~hidden).mean()),
        occluded=bool(hidden.any()),
        slant_distance_m=float(np.linalg.norm(rel)),
        along_track_distance_m=along,
        cross_track_m=cross,
        height_above_threshold_m=height,
        vertical_path_angle_deg=math.degrees(math.atan2(height, along)),
        lateral_path_angle_deg=math.degrees(math.atan2(cross, along)),
        threshold_azimuth_deg=math.degrees(math.atan2(cam_thr[0], cam_thr[2])),
        threshold_elevation_deg=math.degrees(math.atan2(-cam_thr[1], math.hypot(cam_thr[0], cam_thr[2]))),
    )


# What each id counts as when edges are trained or scored (``surface_table``): the runway's own
# surface, the furniture beside and beyond it, paint, lamps, and everything else.
SURFACE_GROUPS: dict[str, tuple[SurfaceId, ...]] = {
    "runway": (SurfaceId.RUNWAY,),
    "runway_paint": (SurfaceId.MARKING,),
    "furniture": (SurfaceId.SHOULDER, SurfaceId.PAD),
    "taxiway_paint": (SurfaceId.TAXIWAY_PAINT,),
    "lights": (SurfaceId.LIGHT,),
}


def surface_table(ids: np.ndarray) -> dict[str, float]:
    """Share of the image per surface class, by ``SurfaceId`` name (lower case), from an id buffer;
    classes absent from the image are left out. ``(H, W)`` uint8 in, fractions summing to 1 out."""
    a = np.asarray(ids)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"ids must be a non-empty (H, W) array, got shape {a.shape}")
    values, counts = np.unique(a, return_counts=True)
    names = {int(s): s.name.lower() for s in SurfaceId}
    return {names.get(int(v), f"id_{int(v)}"): float(c) / a.size for v, c in zip(values, counts, strict=True)}
