"""Image-line and camera geometry: pure functions with shape contracts (see vision/types.py).

The runway estimate works from the sidelines alone: each image line back-projects to a plane
through the camera centre; that plane meets the (level) runway plane in the 3D sideline. The
runway plane's normal in the camera comes from roll and pitch (telemetry) and the camera mount;
its distance from the camera is the height above the runway, or, if the runway width is known,
the width fixes the scale instead. The two sidelines meet at the vanishing point of the runway
direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision.lens import normalised, project_normalised
from vision.types import Intrinsics, Line

__all__ = [
    "RunwayEstimate",
    "body_forward_in_camera",
    "camera_up_vector",
    "clip_line_to_box",
    "cross3",
    "estimate_runway",
    "estimate_runway_one_side",
    "image_centreline",
    "intersect",
    "line_from_points",
    "line_to_frame",
    "polygon_area",
    "polygon_bbox",
    "polygon_intersection_area",
    "polygon_iou",
]


def line_from_points(p0: np.ndarray, p1: np.ndarray) -> Line:
    """The line through two distinct ``(2,)`` points (px)."""
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    d = p1 - p0
    n = math.hypot(d[0], d[1])
    if n < 1e-12:
        raise ValueError(f"points must be distinct, got {p0.tolist()} twice")
    theta = math.atan2(-d[0], d[1])  # normal (cos, sin) = (-dv, du)/n rotated: perpendicular to d
    return Line.canonical(p0[0] * math.cos(theta) + p0[1] * math.sin(theta), theta)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two ``(3,)`` vectors, same bits (the same products and differences), without
    its generic-shape overhead (~10 us a call, a dozen calls a frame)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def intersect(a: Line, b: Line) -> np.ndarray | None:
    """``(2,)`` intersection of two lines, None if (nearly) parallel."""
    p = cross3(a.homogeneous(), b.homogeneous())
    if abs(p[2]) < 1e-12 * max(1.0, abs(p[0]), abs(p[1])):
        return None
    return p[:2] / p[2]


def line_to_frame(line: Line, origin: tuple[float, float], scale: float) -> Line:
    """A line found in a crop resized by ``scale`` back to the frame.

    Crop pixel ``c`` and frame pixel ``p`` relate by ``c = (p - origin) * scale`` (isotropic), so the
    angle is unchanged and ``r_frame = r_crop / scale + origin . n``.
    """
    th = line.theta  # the normal's components as floats: the same arithmetic as with line.normal
    return Line.canonical(line.r / scale + origin[0] * math.cos(th) + origin[1] * math.sin(th), th)


def clip_line_to_box(line: Line, box: tuple[float, float, float, float]) -> np.ndarray | None:
    """``(2, 2)`` part of ``line`` inside ``box = (x, y, w, h)`` (lower end first), None if it misses."""
    x, y, w, h = (float(b) for b in box)
    # the normal, the direction and the foot of the perpendicular from the origin as floats (the
    # arithmetic of line.normal / line.direction, without their arrays: this runs ~5 times a frame)
    c, s = math.cos(line.theta), math.sin(line.theta)
    d = (s, -c)
    p0 = (c * line.r, s * line.r)
    t_lo, t_hi = -math.inf, math.inf
    for k, lo, hi in ((0, x, x + w), (1, y, y + h)):
        if abs(d[k]) < 1e-12:
            if not lo <= p0[k] <= hi:
                return None
            continue
        t0, t1 = sorted(((lo - p0[k]) / d[k], (hi - p0[k]) / d[k]))
        t_lo, t_hi = max(t_lo, t0), min(t_hi, t1)
    if t_hi <= t_lo:
        return None
    seg = np.array([[p0[0] + t_lo * d[0], p0[1] + t_lo * d[1]], [p0[0] + t_hi * d[0], p0[1] + t_hi * d[1]]])
    return seg if seg[0, 1] >= seg[1, 1] else seg[::-1].copy()


def polygon_area(poly: np.ndarray) -> float:
    """Unsigned area of a ``(N, 2)`` polygon (px²)."""
    p = np.asarray(poly, dtype=np.float64)
    return 0.5 * abs(float(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1))))


def polygon_intersection_area(a: np.ndarray, b: np.ndarray) -> float:
    """Area (px²) shared by two convex ``(N, 2)`` polygons."""
    pa = np.asarray(a, dtype=np.float32).reshape(-1, 1, 2)
    pb = np.asarray(b, dtype=np.float32).reshape(-1, 1, 2)
    inter, _ = cv2.intersectConvexConvex(pa, pb)
    return float(inter)


def polygon_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two convex ``(N, 2)`` polygons, in [0, 1]."""
    inter = polygon_intersection_area(a, b)
    union = polygon_area(a) + polygon_area(b) - inter
    return float(inter / union) if union > 0 else 0.0


def polygon_bbox(poly: np.ndarray, width: int, height: int, margin: float = 0.0) -> tuple[int, int, int, int] | None:
    """``(x, y, w, h)`` int box around a polygon, grown by ``margin`` (fraction of its size each
    side) and clipped to a ``width x height`` frame; None if nothing is left."""
    p = np.asarray(poly, dtype=np.float64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    grow = (hi - lo) * margin
    lo, hi = lo - grow, hi + grow
    x0, y0 = max(0, math.floor(lo[0])), max(0, math.floor(lo[1]))
    x1, y1 = min(width, math.ceil(hi[0]) + 1), min(height, math.ceil(hi[1]) + 1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)


# ---------------------------------------------------------------- camera geometry


def camera_up_vector(roll_deg: float, pitch_deg: float, mount_pitch_deg: float = 0.0) -> np.ndarray:
    """``(3,)`` unit "up" (against gravity) in OpenCV camera axes.

    Aircraft body axes FRD, roll about x (right wing down positive), pitch about y (nose up
    positive); the camera looks forward, tilted down by ``mount_pitch_deg``: camera x = body y,
    camera z = cos(b) x_b + sin(b) z_b, camera y = -sin(b) x_b + cos(b) z_b.
    """
    phi, th, b = (math.radians(a) for a in (roll_deg, pitch_deg, mount_pitch_deg))
    down_b = np.array([-math.sin(th), math.sin(phi) * math.cos(th), math.cos(phi) * math.cos(th)])
    cam_in_body = np.array([[0.0, 1.0, 0.0],
                            [-math.sin(b), 0.0, math.cos(b)],
                            [math.cos(b), 0.0, math.sin(b)]])  # rows: camera x, y, z in body axes
    return -(cam_in_body @ down_b)


def body_forward_in_camera(mount_pitch_deg: float = 0.0) -> np.ndarray:
    """``(3,)`` the aircraft's x (nose) axis in camera axes for a camera tilted down by
    ``mount_pitch_deg`` (see :func:`camera_up_vector`)."""
    b = math.radians(mount_pitch_deg)
    return np.array([0.0, -math.sin(b), math.cos(b)])


def _normalised_line(line: Line, intr: Intrinsics) -> np.ndarray:
    """``(3,)`` unit plane normal (camera axes) of the plane through the camera and an image line.

    Two points of the line inside the image are undistorted, so lens distortion is handled to
    first order (a distorted straight line is a curve; we take its chord across the frame)."""
    seg = clip_line_to_box(line, (0, 0, intr.width - 1, intr.height - 1))
    if seg is None:  # outside the image: any two points will do for a pinhole
        p0 = line.normal * line.r
        seg = np.array([p0, p0 + 100 * line.direction])
    if intr.model == "fisheye":
        pts = normalised(seg, intr).reshape(-1, 2)
    else:
        pts = cv2.undistortPoints(seg.reshape(-1, 1, 2).astype(np.float64), intr.K, intr.dist).reshape(-1, 2)
    n = cross3((pts[0, 0], pts[0, 1], 1.0), (pts[1, 0], pts[1, 1], 1.0))
    return n / np.linalg.norm(n)


def _project(x_cam: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """``(2,)`` pixel of a camera-frame point or direction in front of the camera (z > 0)."""
    x = np.asarray(x_cam, np.float64).reshape(3)
    if intr.model == "fisheye":
        return project_normalised(x[:2] / x[2], intr).reshape(2)
    pts, _ = cv2.projectPoints(x.reshape(1, 3), np.zeros(3), np.zeros(3), intr.K, intr.dist)
    return pts.reshape(2)


@dataclass(frozen=True)
class RunwayEstimate:
    """Where the aircraft is relative to the runway, from one pair of sidelines.

    ``lateral_offset_m`` positive right of the centreline; ``heading_error_deg`` positive when the
    aircraft's nose (projected on the runway plane) points right of the runway direction;
    ``runway_width_m`` as measured (meaningful when scaled by height); ``height_m`` the height used
    (measured when scaled by width). ``vanishing_point`` in pixels, None if the lines are parallel.
    """

    lateral_offset_m: float
    heading_error_deg: float
    runway_width_m: float
    height_m: float
    vanishing_point: tuple[float, float] | None
    direction_cam: np.ndarray  # (3,) runway direction (landing), camera axes
    lateral_cam: np.ndarray  # (3,) to the runway's right, camera axes
    sigma_left: float  # lateral position of each sideline divided by height (right positive)
    sigma_right: float


def estimate_runway(
    left: Line,
    right: Line,
    intr: Intrinsics,
    up_cam: np.ndarray,
    height_m: float | None = None,
    runway_width_m: float | None = None,
    forward_cam: np.ndarray | None = None,
) -> RunwayEstimate | None:
    """Lateral offset and heading error from the two sidelines and the runway plane.

    Args:
        left, right: sidelines in full-frame pixels.
        intr: camera intrinsics (distortion handled at two points per line).
        up_cam: ``(3,)`` unit up vector in camera axes (:func:`camera_up_vector`).
        height_m: camera height above the runway; used for the scale when given.
        runway_width_m: known width; fixes the scale when ``height_m`` is None.
        forward_cam: ``(3,)`` the aircraft's nose axis in camera axes
            (:func:`body_forward_in_camera`); the heading error is the angle between its
            horizontal projection and the runway direction. Default: the optical axis.

    Returns:
        None when the geometry is degenerate (a line through the horizon's pole, lines crossing
        below the camera, no scale source).
    """
    g = np.asarray(up_cam, dtype=np.float64)
    g = g / np.linalg.norm(g)
    nl, nr = _normalised_line(left, intr), _normalised_line(right, intr)
    dirs = []
    for n in (nl, nr):
        d = cross3(n, g)
        if np.linalg.norm(d) < 1e-9:
            return None
        d /= np.linalg.norm(d)
        dirs.append(d if d[2] > 0 else -d)  # the runway runs away from the camera
    d = dirs[0] + dirs[1]
    d /= np.linalg.norm(d)
    e = cross3(d, g)  # horizontal, to the right of the runway direction
    sig = []
    for n in (nl, nr):
        den = float(n @ e)
        if abs(den) < 1e-12:
            return None
        sig.append(float(n @ g) / den)  # point -h g + s e lies on the plane n.X = 0: s = h (n.g)/(n.e)
    sl, sr = sig
    if sr - sl <= 1e-9:
        return None  # "left" is not left of "right": wrong association
    if height_m is not None:
        h = float(height_m)
    elif runway_width_m is not None:
        h = float(runway_width_m) / (sr - sl)
    else:
        return None
    f_ax = np.array([0.0, 0.0, 1.0]) if forward_cam is None else np.asarray(forward_cam, dtype=np.float64)
    fwd = f_ax - (f_ax @ g) * g
    fwd /= max(np.linalg.norm(fwd), 1e-12)
    heading = math.degrees(math.atan2(float(cross3(d, fwd) @ (-g)), float(d @ fwd)))
    vp_px = _project(d, intr) if d[2] > 1e-9 else None
    vp = None if vp_px is None else (float(vp_px[0]), float(vp_px[1]))
    return RunwayEstimate(
        lateral_offset_m=-h * (sl + sr) / 2,
        heading_error_deg=heading,
        runway_width_m=h * (sr - sl),
        height_m=h,
        vanishing_point=vp,
        direction_cam=d,
        lateral_cam=e,
        sigma_left=sl,
        sigma_right=sr,
    )


def estimate_runway_one_side(
    line: Line,
    side: int,
    intr: Intrinsics,
    up_cam: np.ndarray,
    height_m: float,
    runway_width_m: float,
    forward_cam: np.ndarray | None = None,
) -> RunwayEstimate | None:
    """Lateral offset and heading error from one sideline, the height and the known width.

    The sideline's plane meets the runway plane (``height_m`` below the camera) in the 3D
    sideline: its direction is the runway's, its lateral position ``s`` (right positive) that of
    the edge; the centreline is half the width further in. ``side`` is -1 for the left sideline,
    +1 for the right. The other side's ``sigma`` is implied by the width (not measured), and
    ``runway_width_m`` is the known width. None when the geometry is degenerate.
    """
    if side not in (-1, 1):
        raise ValueError(f"side must be -1 (left) or +1 (right), got {side}")
    if not (height_m > 0 and runway_width_m > 0):
        return None
    g = np.asarray(up_cam, dtype=np.float64)
    g = g / np.linalg.norm(g)
    n = _normalised_line(line, intr)
    d = cross3(n, g)
    if np.linalg.norm(d) < 1e-9:
        return None
    d /= np.linalg.norm(d)
    d = d if d[2] > 0 else -d
    e = cross3(d, g)
    den = float(n @ e)
    if abs(den) < 1e-12:
        return None
    sig = float(n @ g) / den
    h, w = float(height_m), float(runway_width_m)
    sl, sr = (sig, sig + w / h) if side < 0 else (sig - w / h, sig)
    f_ax = np.array([0.0, 0.0, 1.0]) if forward_cam is None else np.asarray(forward_cam, dtype=np.float64)
    fwd = f_ax - (f_ax @ g) * g
    fwd /= max(np.linalg.norm(fwd), 1e-12)
    heading = math.degrees(math.atan2(float(cross3(d, fwd) @ (-g)), float(d @ fwd)))
    vp_px = _project(d, intr) if d[2] > 1e-9 else None
    vp = None if vp_px is None else (float(vp_px[0]), float(vp_px[1]))
    return RunwayEstimate(
        lateral_offset_m=-h * (sl + sr) / 2,
        heading_error_deg=heading,
        runway_width_m=w,
        height_m=h,
        vanishing_point=vp,
        direction_cam=d,
        lateral_cam=e,
        sigma_left=sl,
        sigma_right=sr,
    )


def image_centreline(left: Line, right: Line, v_ref: float, est: RunwayEstimate | None = None,
                     intr: Intrinsics | None = None) -> Line | None:
    """The image of the runway centreline.

    With a runway estimate (attitude known) it is projected exactly: it passes through the
    vanishing point and the image of the ground point midway between the sidelines. Without one,
    it joins the sidelines' crossing to their midpoint on row ``v_ref`` (exact when the camera
    does not roll; an image row is then a ground line at constant depth, and midpoints survive).
    """
    if est is not None and intr is not None and est.vanishing_point is not None:
        g_dir = cross3(est.direction_cam, est.lateral_cam)  # = up
        mid = -g_dir + 0.5 * (est.sigma_left + est.sigma_right) * est.lateral_cam  # height-free
        if mid[2] > 1e-9:
            p = _project(mid, intr)
            vp = np.asarray(est.vanishing_point)
            if np.linalg.norm(p - vp) > 1e-6:
                return line_from_points(p, vp)
    ul, ur = left.u_at(v_ref), right.u_at(v_ref)
    if not (math.isfinite(ul) and math.isfinite(ur)):
        return None
    mid = np.array([(ul + ur) / 2, v_ref])
    vp = intersect(left, right)
    if vp is None or np.linalg.norm(vp - mid) < 1e-6:  # parallel in the image: the mean line
        return Line.canonical(left.r / 2 + right.r / 2, (left.theta + right.theta) / 2)
    return line_from_points(mid, vp)
