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

from scenes import lens
from scenes.camera import nose_coverage_at
from scenes.geometry import NEAR_M, project_points, world_to_camera
from scenes.types import CameraIntrinsics, CameraModel, CameraPose, RunwayGeometry, SurfaceId, TerrainGrid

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
    visible_fraction: float  # of the runway area, inside the image and not behind terrain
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
    terrain_hidden_fraction: float = 0.0  # of the runway area, inside the image but behind terrain
    # the sidelines' images as (N, 2) polylines inside the image, near end first: through a
    # distorted lens a sideline is a curve, which the (2, 2) segments above only span
    left_sideline_curve_px: np.ndarray | None = None
    right_sideline_curve_px: np.ndarray | None = None
    # the same segments in the *undistorted* image (the pinhole image with the same K, where a
    # sideline is straight again): the distorted segment's end points (exact: images of points of
    # the 3-D line) mapped through the lens's undistortion, so the line between them is the visible
    # part's image. None for a pinhole lens, whose undistorted image is the image itself (use the
    # segments above), and wherever the distorted segment is None.
    left_sideline_und_px: np.ndarray | None = None
    right_sideline_und_px: np.ndarray | None = None
    centreline_und_px: np.ndarray | None = None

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
    if intr.distorted:
        curve = project_curve(a_enu, b_enu, pose, intr)
        return None if curve is None else curve[[0, -1]]
    near = _clip_near(a_enu, b_enu, pose)
    if near is None:
        return None
    uv, _ = project_points(np.stack(near), pose, intr)
    return clip_segment_to_image(uv[0], uv[1], intr.width, intr.height)


def undistort_pixels(uv: np.ndarray, intr: CameraIntrinsics) -> np.ndarray:
    """(..., 2) pixels of ``intr``'s (distorted) image → pixels of its undistorted image (pinhole,
    same K), by ``scenes.lens.undistort``: the inverse of the projection ``project_points`` applies.
    A copy for a pinhole lens."""
    uv = np.asarray(uv, dtype=np.float64)
    if not intr.distorted:
        return uv.copy()
    xd = np.stack([(uv[..., 0] - intr.cx) / intr.fx, (uv[..., 1] - intr.cy) / intr.fy], axis=-1)
    # more iterations than the canvas's 25: a strong lens's edge converges slowly, and the truth
    # must lie on the pinhole line to well under a tenth of a pixel
    xu = lens.undistort(xd, intr.model, intr.lens_coeffs, iterations=200)
    return np.stack([intr.fx * xu[..., 0] + intr.cx, intr.fy * xu[..., 1] + intr.cy], axis=-1)


_ROUND_TRIP_PX = 0.05  # a seen point's undistortion returns to its pinhole image within this


def _pinhole_of(intr: CameraIntrinsics) -> CameraIntrinsics:
    """The undistorted image's camera: the same size and K, no lens."""
    return CameraIntrinsics(intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)


def undistorted_segment(seg: np.ndarray | None, intr: CameraIntrinsics) -> np.ndarray | None:
    """A segment of ``runway_truth`` (distorted pixels) → its ends in the undistorted image; None for
    a pinhole lens (the image is its own undistorted image) or a segment not in view."""
    if seg is None or not intr.distorted:
        return None
    return undistort_pixels(seg, intr)


def _clip_near(a_enu: np.ndarray, b_enu: np.ndarray, pose: CameraPose) -> tuple[np.ndarray, np.ndarray] | None:
    ca, cb = world_to_camera(np.stack([a_enu, b_enu]), pose)
    za, zb = ca[2], cb[2]
    if za < NEAR_M and zb < NEAR_M:
        return None
    a, b = np.asarray(a_enu, np.float64), np.asarray(b_enu, np.float64)
    if za < NEAR_M:
        a = a + (b - a) * (NEAR_M - za) / (zb - za)
    elif zb < NEAR_M:
        b = b + (a - b) * (NEAR_M - zb) / (za - zb)
    return a, b


def project_curve(
    a_enu: np.ndarray, b_enu: np.ndarray, pose: CameraPose, intr: CameraIntrinsics, samples: int = 257
) -> np.ndarray | None:
    """A 3-D segment → (N, 2) its image as a polyline, from where it enters the image to where it
    leaves (after the near-plane clip); or None. Points are evenly spaced in the pinhole image
    rather than along the segment (so a sideline that starts under the camera is as finely drawn
    there as far out): a first pass finds the part inside the image, a second draws it."""
    near = _clip_near(a_enu, b_enu, pose)
    if near is None:
        return None
    a, b = near
    za, zb = world_to_camera(np.stack([a, b]), pose)[:, 2]

    def at(lo: float, hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # world fraction λ at image fraction t between lo and hi (projective spacing)
        t = np.linspace(0, 1, samples)
        p, q = a + lo * (b - a), a + hi * (b - a)
        zp, zq = za + lo * (zb - za), za + hi * (zb - za)
        mu = t * zp / (t * zp + (1 - t) * zq)
        lam = lo + mu * (hi - lo)
        pts = p + mu[:, None] * (q - p)
        uv, _ = project_points(pts, pose, intr)
        with np.errstate(invalid="ignore"):
            inside = (
                (uv[:, 0] >= -0.5) & (uv[:, 0] <= intr.width - 0.5)
                & (uv[:, 1] >= -0.5) & (uv[:, 1] <= intr.height - 0.5)
            )
            # a lens polynomial folds back far outside its field (Brown-Conrady's radius falls again
            # beyond its peak): a point far off the axis, under the camera say, can land inside the
            # image although the lens never shows it there. Only points the undistortion brings
            # back to where they came from are seen.
            pin = project_points(pts, pose, _pinhole_of(intr))[0]
            inside &= np.all(np.abs(undistort_pixels(uv, intr) - pin) < _ROUND_TRIP_PX, axis=1)
        return lam, uv, inside

    lam, uv, inside = at(0.0, 1.0)
    if not inside.any():
        return None
    idx = np.flatnonzero(inside)
    lo, hi = lam[max(idx[0] - 1, 0)], lam[min(idx[-1] + 1, samples - 1)]
    lam, uv, inside = at(float(lo), float(hi))
    idx = np.flatnonzero(inside)
    return uv[idx[0]:idx[-1] + 1]


_N_ALONG, _N_ACROSS = 240, 9  # the grid of runway points the visible fractions count


def _surface_samples(rwy: RunwayGeometry, n_along: int = _N_ALONG, n_across: int = _N_ACROSS) -> np.ndarray:
    """(n_along·n_across, 3) points at the centres of a regular grid over the runway area."""
    s = (np.arange(n_along) + 0.5) / n_along * rwy.landing_distance_available_m
    t = ((np.arange(n_across) + 0.5) / n_across - 0.5) * rwy.width_m
    ss, tt = np.meshgrid(s, t, indexing="ij")
    return rwy.to_enu(ss.ravel(), tt.ravel())


TERRAIN_CLEARANCE_M = 0.5  # ground must rise this far through a sight line to hide what is behind


def terrain_clearance(
    points_enu: np.ndarray, eye_enu: np.ndarray, terrain: TerrainGrid, max_steps: int = 512
) -> np.ndarray:
    """(N,) metres: the least height of the sight line from ``eye_enu`` to each of the (N, 3)
    points above the ground of ``terrain`` (negative: the ground rises through the line). A ray
    march at a quarter of the grid spacing (at most ``max_steps`` samples per line) over the part
    of the line below the grid's highest point; the last metre before the point is left out, so a
    point on the ground does not hide itself."""
    p = np.asarray(points_enu, dtype=np.float64).reshape(-1, 3)
    eye = np.asarray(eye_enu, dtype=np.float64)
    top = float(np.max(terrain.heights_m))
    out = np.full(len(p), np.inf)
    low = np.minimum(p[:, 2], eye[2]) < top + TERRAIN_CLEARANCE_M  # lines entirely above the terrain miss it
    if not low.any():
        return out
    p = p[low]
    d = p - eye
    length = np.linalg.norm(d, axis=1)
    # the part of each line below the highest ground: from t0 (eye above it) to t1 (1 m short of the point)
    dz = np.where(np.abs(d[:, 2]) > 1e-9, d[:, 2], -1e-9)
    t_cross = np.clip((top + TERRAIN_CLEARANCE_M - eye[2]) / dz, 0.0, 1.0)
    t0 = np.where(eye[2] > top + TERRAIN_CLEARANCE_M, t_cross, 0.0)
    t1 = np.maximum(1.0 - 1.0 / np.maximum(length, 1.0), 0.0)
    t1 = np.where(p[:, 2] > top + TERRAIN_CLEARANCE_M, np.minimum(t1, t_cross), t1)
    span = np.maximum(t1 - t0, 0.0)
    n = int(np.clip(np.ceil(float((span * length).max()) / (0.25 * terrain.spacing_m)), 8, max_steps))
    t = t0[:, None] + span[:, None] * (np.arange(n + 1) / n)[None, :]
    pts = eye + t[..., None] * d[:, None, :]  # (N, n + 1, 3)
    ground = terrain.height_at(pts[..., 0], pts[..., 1])
    out[low] = np.min(pts[..., 2] - ground, axis=1)
    return out


def behind_terrain(points_enu: np.ndarray, eye_enu: np.ndarray, terrain: TerrainGrid) -> np.ndarray:
    """(N,) bool: the ground of ``terrain`` hides each of the (N, 3) points from ``eye_enu``."""
    return terrain_clearance(points_enu, eye_enu, terrain) < -TERRAIN_CLEARANCE_M


def _terrain_hidden_samples(rwy: RunwayGeometry, eye: np.ndarray, terrain: TerrainGrid) -> np.ndarray:
    """``behind_terrain`` for the points of ``_surface_samples``, from the clearance of sight lines
    to a coarser grid over the runway (it varies smoothly over the pavement), bilinearly interpolated."""
    fine_s = (np.arange(_N_ALONG) + 0.5) / _N_ALONG * rwy.landing_distance_available_m
    fine_t = ((np.arange(_N_ACROSS) + 0.5) / _N_ACROSS - 0.5) * rwy.width_m
    cs = np.linspace(fine_s[0], fine_s[-1], 61)
    ct = np.array([fine_t[0], 0.0, fine_t[-1]])
    ss, tt = np.meshgrid(cs, ct, indexing="ij")
    clear = terrain_clearance(rwy.to_enu(ss.ravel(), tt.ravel()), eye, terrain).reshape(ss.shape)
    clear = np.minimum(clear, 1e6)  # inf (lines above all terrain) interpolates as a large number
    along = np.stack([np.interp(fine_s, cs, clear[:, k]) for k in range(3)], axis=1)  # (n_along, 3)
    fine = np.stack([np.interp(fine_t, ct, row) for row in along])  # (n_along, n_across)
    return (fine < -TERRAIN_CLEARANCE_M).ravel()


def runway_truth(
    rwy: RunwayGeometry,
    pose: CameraPose,
    intr: CameraIntrinsics,
    model: CameraModel | None = None,
    terrain: TerrainGrid | None = None,
) -> RunwayTruth:
    """Ground truth of ``rwy`` seen by the camera (``model`` gives the mount's occlusion; with
    ``terrain``, the parts of the runway a ridge or hill hides from the camera are not visible)."""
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

    def curve(t: float) -> np.ndarray | None:
        a, b = rwy.to_enu(np.array(s0), np.array(t)), rwy.to_enu(np.array(s1), np.array(t))
        if not intr.distorted:
            seg = project_segment(a, b, pose, intr)
            return seg
        return project_curve(a, b, pose, intr, 129)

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
    by_terrain = np.zeros_like(inside)
    if terrain is not None and inside.any():
        by_terrain = _terrain_hidden_samples(rwy, pose.position, terrain) & inside
    if model.mount == "nose" and inside.any():
        hidden[inside] = nose_coverage_at(suv[inside], intr, model.nose_top_deg) >= 0.5
    thr = np.asarray(rwy.threshold_enu_m, dtype=np.float64)
    rel = pose.position - thr
    along = -float(rel @ rwy.axis_enu)
    cross = float(rel @ rwy.right_enu)
    height = float(rel[2])
    cam_thr = world_to_camera(thr[None], pose)[0]
    left, right = side(-h), side(h)
    centre = project_segment(
        rwy.to_enu(np.array(0.0), np.array(0.0)),
        rwy.to_enu(np.array(rwy.landing_distance_available_m), np.array(0.0)),
        pose,
        intr,
    )
    return RunwayTruth(
        corners_px=sort_corners_lard(uv) if in_front else uv,
        corners_in_front=in_front,
        left_sideline_px=left,
        right_sideline_px=right,
        centreline_px=centre,
        visible_fraction=float((inside & ~by_terrain).mean()),
        unoccluded_fraction=float((inside & ~hidden & ~by_terrain).mean()),
        occluded=bool(hidden.any()),
        slant_distance_m=float(np.linalg.norm(rel)),
        along_track_distance_m=along,
        cross_track_m=cross,
        height_above_threshold_m=height,
        vertical_path_angle_deg=math.degrees(math.atan2(height, along)),
        lateral_path_angle_deg=math.degrees(math.atan2(cross, along)),
        threshold_azimuth_deg=math.degrees(math.atan2(cam_thr[0], cam_thr[2])),
        threshold_elevation_deg=math.degrees(math.atan2(-cam_thr[1], math.hypot(cam_thr[0], cam_thr[2]))),
        terrain_hidden_fraction=float(by_terrain.mean()),
        left_sideline_curve_px=curve(-h),
        right_sideline_curve_px=curve(h),
        left_sideline_und_px=undistorted_segment(left, intr),
        right_sideline_und_px=undistorted_segment(right, intr),
        centreline_und_px=undistorted_segment(centre, intr),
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
