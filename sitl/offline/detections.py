"""The detections table: one row per frame the vision pipeline saw (``runway-sitl vision``,
``onboard --out``): status, confidence, the Kalman sidelines as (r, theta) and as segments, the
measured lines, the RoI, offsets and per-stage timings. ``undistorted`` (bool) says the lines and
segments are in the undistorted image (a distorted lens, ``Detection.undistorted``), the RoI in the
camera's own pixels either way."""

from __future__ import annotations

import numpy as np

from vision.types import Detection, Sideline

TIMING_KEYS = ("detect", "track", "track_init", "edges", "lines", "kalman", "geometry", "total")
_SEG = ("u0", "v0", "u1", "v1")
DETECTION_COLUMNS: tuple[str, ...] = (
    "frame", "time_s", "status", "confidence",
    *(f"{side}_{k}" for side in ("left", "right") for k in ("r_px", "theta_rad", *_SEG)),
    "centre_r_px", "centre_theta_rad",
    "measured_left_r_px", "measured_left_theta_rad", "measured_right_r_px", "measured_right_theta_rad",
    "roi_x", "roi_y", "roi_w", "roi_h", "lateral_offset_m", "heading_error_deg", "bad_frames", "note",
    *(f"ms_{k}" for k in TIMING_KEYS),
    "undistorted",
)


def detection_row(det: Detection, frame: int, time_s: float | None) -> dict[str, object]:
    """One row of the detections table (columns :data:`DETECTION_COLUMNS`; None where missing).
    Segments are the Kalman sidelines clipped to the RoI box, lower end first."""
    rec = det.as_record()
    row: dict[str, object] = {c: rec.get(c) for c in DETECTION_COLUMNS}
    row["frame"], row["time_s"] = int(frame), time_s

    def seg(prefix: str, s: Sideline | None) -> None:
        pts = None if s is None or s.segment is None else np.asarray(s.segment, dtype=float).reshape(4)
        for k, v in zip(_SEG, pts if pts is not None else [None] * 4, strict=True):
            row[f"{prefix}_{k}"] = None if v is None else float(v)

    seg("left", det.left)
    seg("right", det.right)
    c = det.centreline
    row["centre_r_px"] = None if c is None else c.line.r
    row["centre_theta_rad"] = None if c is None else c.line.theta
    return row




def detections_table(rows: list[dict]):  # -> pyarrow.Table
    """The rows as a table with one type per column (a column of None stays typed)."""
    import pyarrow as pa

    cols = {c: [r.get(c) for r in rows] for c in DETECTION_COLUMNS}
    ints = ("frame", "bad_frames", "roi_x", "roi_y", "roi_w", "roi_h")
    types = {c: pa.string() if c in ("status", "note") else (pa.int64() if c in ints else pa.float64())
             for c in DETECTION_COLUMNS}
    types["undistorted"] = pa.bool_()
    return pa.table({c: pa.array(v, type=types[c]) for c, v in cols.items()})
