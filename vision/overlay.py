"""The paper's Figure 4 on a copy of the frame: RoI box, Hough lines in red, merged lines in
blue, Kalman lines in green; plus the runway polygon, the centreline and a status line.

A detection from a distorted lens has its lines in the undistorted image (``Detection.undistorted``):
each is clipped there, sampled, the samples distorted back (:func:`vision.lens.distort_points`)
and drawn as a polyline, so a sideline follows the curve it is in the frame."""

from __future__ import annotations

import cv2
import numpy as np

from vision.geometry import clip_line_to_box
from vision.lens import distort_points, undistort_points
from vision.types import Detection, Intrinsics, Line

__all__ = ["COLOURS", "draw_overlay"]

COLOURS = {  # BGR
    "roi": (0, 255, 255),
    "polygon": (255, 0, 255),
    "hough": (0, 0, 255),
    "merged": (255, 0, 0),
    "kalman": (0, 255, 0),
    "centre": (255, 255, 0),
    "text": (255, 255, 255),
}


def _draw_line(img: np.ndarray, line: Line | None, box: tuple[int, int, int, int], colour: tuple[int, int, int],
               thickness: int) -> None:
    if line is None:
        return
    seg = clip_line_to_box(line, box)
    if seg is None:
        return
    p0, p1 = (tuple(int(round(c)) for c in p) for p in seg)
    cv2.line(img, p0, p1, colour, thickness, cv2.LINE_AA)


def _draw_curve(img: np.ndarray, line: Line | None, box: tuple[int, int, int, int], colour: tuple[int, int, int],
                thickness: int, intr: Intrinsics, samples: int = 48) -> None:
    """An undistorted-image line, clipped to ``box`` (undistorted px), drawn distorted."""
    if line is None:
        return
    seg = clip_line_to_box(line, box)
    if seg is None:
        return
    t = np.linspace(0.0, 1.0, samples)[:, None]
    pts = distort_points(seg[0] + t * (seg[1] - seg[0]), intr)
    cv2.polylines(img, [np.round(pts).astype(np.int32)], False, colour, thickness, cv2.LINE_AA)


def _undistorted_box(poly: np.ndarray, intr: Intrinsics) -> tuple[int, int, int, int]:
    """The box around the undistorted image of a polygon given in the camera's pixels."""
    p = np.asarray(poly, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    t = np.linspace(0.0, 1.0, 16, endpoint=False)[None, :, None]
    pts = undistort_points((p[:, None, :] + t * (q - p)[:, None, :]).reshape(-1, 2), intr)
    lo, hi = np.floor(pts.min(axis=0)), np.ceil(pts.max(axis=0))
    return int(lo[0]), int(lo[1]), int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1


def draw_overlay(frame: np.ndarray, det: Detection, thickness: int = 1, text: bool = True,
                 intrinsics: Intrinsics | None = None) -> np.ndarray:
    """A ``(H, W, 3)`` uint8 BGR copy of ``frame`` (BGR or grey) with ``det`` drawn on it.

    ``intrinsics``: the camera's, needed to draw a detection whose lines are undistorted."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim not in (2, 3):
        raise ValueError(f"frame must be an (H, W[, 3]) uint8 array, got {getattr(frame, 'shape', type(frame))}")
    lens = intrinsics if det.undistorted else None
    if det.undistorted and (intrinsics is None or not intrinsics.distorted):
        raise ValueError("the detection's lines are in the undistorted image: pass the distorted camera's "
                         "intrinsics to draw them")
    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    h, w = img.shape[:2]
    full = (0, 0, w - 1, h - 1)
    box = full
    if det.roi is not None:
        x, y, bw, bh = det.roi.bbox
        box = (x, y, bw, bh)
        cv2.rectangle(img, (x, y), (x + bw - 1, y + bh - 1), COLOURS["roi"], thickness)
        cv2.polylines(img, [np.round(det.roi.polygon).astype(np.int32)], True, COLOURS["polygon"], 1, cv2.LINE_AA)

    if lens is not None:
        line_box = box if det.roi is None else _undistorted_box(np.array(
            [[box[0], box[1]], [box[0] + box[2] - 1, box[1]], [box[0] + box[2] - 1, box[1] + box[3] - 1],
             [box[0], box[1] + box[3] - 1]], float), lens)
        frame_box = _undistorted_box(np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], float), lens)

        def draw(line: Line | None, in_roi: bool, colour: tuple[int, int, int], th: int) -> None:
            _draw_curve(img, line, line_box if in_roi else frame_box, colour, th, lens)
    else:
        def draw(line: Line | None, in_roi: bool, colour: tuple[int, int, int], th: int) -> None:
            _draw_line(img, line, box if in_roi else full, colour, th)

    for hl in det.hough:
        draw(hl.line, True, COLOURS["hough"], 1)
    for m in (det.measured_left, det.measured_right):
        draw(m, True, COLOURS["merged"], thickness + 1)
    for s in (det.left, det.right):
        draw(None if s is None else s.line, False, COLOURS["kalman"], thickness)
    if det.centreline is not None:
        draw(det.centreline.line, True, COLOURS["centre"], thickness)
    if text:
        msg = f"#{det.frame_index} {det.status.value} conf {det.confidence:.2f}"
        if det.lateral_offset_m is not None and det.heading_error_deg is not None:
            msg += f"  off {det.lateral_offset_m:+.1f} m  hdg {det.heading_error_deg:+.1f} deg"
        cv2.putText(img, msg, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, msg, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, COLOURS["text"], 1, cv2.LINE_AA)
    return img
