"""The paper's Figure 4 on a copy of the frame: RoI box, Hough lines in red, merged lines in
blue, Kalman lines in green; plus the runway polygon, the centreline and a status line."""

from __future__ import annotations

import cv2
import numpy as np

from vision.geometry import clip_line_to_box
from vision.types import Detection, Line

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


def draw_overlay(frame: np.ndarray, det: Detection, thickness: int = 1, text: bool = True) -> np.ndarray:
    """A ``(H, W, 3)`` uint8 BGR copy of ``frame`` (BGR or grey) with ``det`` drawn on it."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim not in (2, 3):
        raise ValueError(f"frame must be an (H, W[, 3]) uint8 array, got {getattr(frame, 'shape', type(frame))}")
    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    h, w = img.shape[:2]
    full = (0, 0, w - 1, h - 1)
    box = full
    if det.roi is not None:
        x, y, bw, bh = det.roi.bbox
        box = (x, y, bw, bh)
        cv2.rectangle(img, (x, y), (x + bw - 1, y + bh - 1), COLOURS["roi"], thickness)
        cv2.polylines(img, [np.round(det.roi.polygon).astype(np.int32)], True, COLOURS["polygon"], 1, cv2.LINE_AA)
    for hl in det.hough:
        _draw_line(img, hl.line, box, COLOURS["hough"], 1)
    for m in (det.measured_left, det.measured_right):
        _draw_line(img, m, box, COLOURS["merged"], thickness + 1)
    for s in (det.left, det.right):
        _draw_line(img, None if s is None else s.line, full, COLOURS["kalman"], thickness)
    if det.centreline is not None:
        _draw_line(img, det.centreline.line, box, COLOURS["centre"], thickness)
    if text:
        msg = f"#{det.frame_index} {det.status.value} conf {det.confidence:.2f}"
        if det.lateral_offset_m is not None and det.heading_error_deg is not None:
            msg += f"  off {det.lateral_offset_m:+.1f} m  hdg {det.heading_error_deg:+.1f} deg"
        cv2.putText(img, msg, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, msg, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, COLOURS["text"], 1, cv2.LINE_AA)
    return img
