"""The onboard vision pipeline replayed on a video file or a folder of stills (``runway-sitl vision``).

Writes to ``--out``: ``detections.parquet`` and ``detections.csv`` (one row per frame: status,
confidence, the Kalman sidelines as (r, theta) and as segments, the measured lines, the RoI,
offsets, timings), ``overlay.mp4`` (the paper's Figure 4 drawn on every frame) and
``summary.json``. Works on the user's own footage: the pipeline sees only frames and intrinsics.

The paper's evaluation protocol: with ``--roi x,y,w,h`` (every frame) or ``--roi-table FILE``
(per frame) the RoI is given instead of found by feature matching and tracking, so edges, Hough
and Kalman can be judged on footage of airports that have no reference bank.

Every input is checked before any work: the video opens and its first frame decodes, the bank
loads and was made for frames of this size, the intrinsics match the frames, every image of a
folder has the same size, the RoIs are inside the frame. Frames that fail to decode mid-video are
counted and the pipeline coasts over them; the tables are written atomically at the end (also
when interrupted, with what was processed so far).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sitl.config.values import parse_floats
from sitl.errors import InputError
from sitl.offline.detections import detection_row, detections_table
from sitl.offline.inputs import check_folder_sizes, load_intrinsics, load_roi_table, roi_from_values, sf_model_path
from sitl.output.run_folder import RunFolder
from vision.edges import EdgeConfig
from vision.io import FrameSourceError, open_frames
from vision.overlay import draw_overlay
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.references import BankError, ReferenceBank
from vision.roi import RoiConfig
from vision.tracker import TrackerConfig
from vision.types import Roi

MAX_FRAME_PIXELS = 4096 * 4096  # a camera frame, not a satellite image: bigger is refused, not ground through


@dataclass(frozen=True)
class VisionReplayOptions:
    """What ``runway-sitl vision`` takes (the CLI's flags, one field each)."""

    input: str
    out: str
    references: str | None = None
    edges: str = "canny"
    sf_trees: int = 2
    sf_blur: float = 0.0
    sf_noise_gate: float = 2.0
    sf_snap: int = 3
    sf_model: str | None = None
    intrinsics: str | None = None
    hfov: float | None = None
    roi: str | None = None
    roi_table: str | None = None
    fps: float | None = None
    redetect_every: int = 10
    coast_frames: int = 15
    keyframes: bool = False
    max_frames: int | None = None
    any_bank_size: bool = False
    no_video: bool = False


# Output video ---------------------------------------------------------------------------------


class VideoOut:
    """The overlay video: ``sitl.bridges.video.Mp4Writer`` (H.264) when the size is even, else OpenCV's
    mp4v. Written under a hidden name and renamed on close, so a failed run leaves none."""

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        self.path = path
        self._mp4 = None
        self._cv: cv2.VideoWriter | None = None
        if width % 2 == 0 and height % 2 == 0:
            try:
                from sitl.bridges.video import Mp4Writer
            except ImportError:
                Mp4Writer = None  # noqa: N806
            if Mp4Writer is not None:
                self._mp4 = Mp4Writer(path, width, height, fps)
                self.writer = "libx264 (sitl.bridges.video.Mp4Writer)"
                return
        self._tmp = path.with_name(f".{path.stem}.tmp.mp4")
        self._cv = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
        if not self._cv.isOpened():
            raise OSError(f"cannot open a video writer for {path}")
        self.writer = "mp4v (cv2.VideoWriter)"

    def write(self, frame_bgr: np.ndarray, time_s: float) -> None:
        if self._mp4 is not None:
            self._mp4.write(np.ascontiguousarray(frame_bgr[..., ::-1]), time_s)
        elif self._cv is not None:
            self._cv.write(frame_bgr)

    def close(self) -> None:
        if self._mp4 is not None:
            self._mp4.close()
        elif self._cv is not None:
            self._cv.release()
            self._tmp.replace(self.path)

    def abort(self) -> None:
        if self._mp4 is not None:
            self._mp4.abort()
        elif self._cv is not None:
            self._cv.release()
            self._tmp.unlink(missing_ok=True)



# The run ---------------------------------------------------------------------------------------


def _first_frame(src) -> tuple[np.ndarray, Iterator[tuple[int, np.ndarray | None]], list]:
    """The first decodable frame, and an iterator that replays what was read before it."""
    it = iter(src)
    seen = []
    for i, frame in it:
        seen.append((i, frame))
        if frame is not None:
            return frame, it, seen
        if len(seen) >= 30:
            break
    raise InputError(str(src.path), "", f"no decodable frame among the first {len(seen)}")


def _replay(seen: list, it: Iterator) -> Iterator[tuple[int, np.ndarray | None]]:
    yield from seen
    yield from it


def run_vision(args: VisionReplayOptions) -> dict:
    """Check every input, then run the pipeline over the frames and write the outputs (one run
    folder: detections.parquet/.csv, overlay.mp4, summary.json)."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "exists and is not a folder")
    if args.roi and args.roi_table:
        raise InputError("--roi", args.roi, "give --roi or --roi-table, not both")
    if not (args.references or args.roi or args.roi_table):
        raise InputError("--references", "", "needed to find the runway (or give the RoI: --roi / --roi-table)")
    if args.fps is not None and not (math.isfinite(args.fps) and args.fps > 0):
        raise InputError("--fps", str(args.fps), "must be > 0")
    try:
        src = open_frames(args.input)
    except FrameSourceError as exc:
        raise InputError(args.input, "", str(exc)) from None
    with src:
        folder_size = check_folder_sizes(src.path) if src.kind == "images" else None
        bank = None
        if args.references:
            try:
                bank = ReferenceBank.load(args.references)
            except BankError as exc:
                raise InputError("--references", args.references, str(exc)) from None
        first, it, seen = _first_frame(src)
        h, w = first.shape[:2]
        if w * h > MAX_FRAME_PIXELS:
            raise InputError(args.input, "", f"frames are {w}x{h}; at most {MAX_FRAME_PIXELS / 1e6:.0f} megapixels "
                             "are processed (scale the video down first, e.g. to 1920x1080)")
        if folder_size is not None and folder_size != (w, h):
            raise InputError(args.input, "", f"images are {folder_size[0]}x{folder_size[1]}, first decoded {w}x{h}")
        if bank is not None and not args.any_bank_size:
            shapes = sorted({r.shape for r in bank.references})
            if (h, w) not in shapes:
                sizes = ", ".join(f"{s[1]}x{s[0]}" for s in shapes)
                raise InputError("--references", args.references, f"the bank's references are {sizes} but the "
                                 f"frames are {w}x{h} (rebuild it for this camera, or pass --any-bank-size)")
        intr = load_intrinsics(args.intrinsics, w, h, args.hfov)
        rois: dict[int, Roi] = {}
        fixed: Roi | None = None
        if args.roi:
            vals = parse_floats(args.roi, 8 if args.roi.count(",") == 7 else 4, "--roi")
            fixed = roi_from_values(vals, w, h, "--roi")
        elif args.roi_table:
            rois = load_roi_table(args.roi_table, w, h)
        sf_model = sf_model_path(args.sf_model) if args.edges == "sf" else None
        try:
            edges = EdgeConfig(method=args.edges, model_path=sf_model, sf_trees=args.sf_trees,
                               sf_blur_sigma=args.sf_blur, sf_noise_gate=args.sf_noise_gate,
                               sf_snap_px=args.sf_snap)
            cfg = PipelineConfig(edges=edges, tracker=TrackerConfig(redetect_every=args.redetect_every),
                                 coast_frames=args.coast_frames, roi=RoiConfig(keyframe=args.keyframes))
            pipe = VisionPipeline(cfg, bank, intr)
        except ValueError as exc:  # a model file OpenCV must not see, bad numbers
            # the flag whose EdgeConfig field the message names, else the model file (--edges sf)
            named = [(flag, str(v)) for field, flag, v in (("sf_blur_sigma", "--sf-blur", args.sf_blur),
                                                           ("sf_noise_gate", "--sf-noise-gate", args.sf_noise_gate),
                                                           ("sf_snap_px", "--sf-snap", args.sf_snap))
                     if field in str(exc)]
            flag, value = named[0] if named else ("--edges" if args.edges == "sf" else "config", "")
            raise InputError(flag, value, str(exc)) from None
        fps = args.fps or src.fps or 30.0
        return _process(args, out, pipe, _replay(seen, it), fixed, rois, (w, h), fps, src)


def _process(args: VisionReplayOptions, out: Path, pipe: VisionPipeline, frames: Iterator, fixed: Roi | None,
             rois: dict[int, Roi], size: tuple[int, int], fps: float, src) -> dict:  # noqa: ANN001 - a FrameSource
    folder = RunFolder(out)
    video = None if args.no_video else VideoOut(folder.path("overlay.mp4"), size[0], size[1], fps)
    rows: list[dict] = []
    blank = np.zeros((size[1], size[0], 3), np.uint8)
    t0 = time.perf_counter()
    status = "complete"
    try:
        for index, frame in frames:
            if args.max_frames is not None and len(rows) >= args.max_frames:
                break
            roi = fixed if fixed is not None else rois.get(index)
            det = pipe.process(frame, None, roi=roi)
            rows.append(detection_row(det, index, index / fps))
            if video is not None:
                shown = frame if isinstance(frame, np.ndarray) and frame.shape[:2] == blank.shape[:2] else blank
                video.write(draw_overlay(shown, det, intrinsics=pipe.intrinsics), index / fps)
    except BaseException:
        status = "interrupted"
        if video is not None:
            video.abort()
            video = None
        raise
    finally:
        if video is not None and status == "complete":
            video.close()
        summary = _summary(rows, src, video, status, time.perf_counter() - t0, args)
        folder.write_table("detections.parquet", detections_table(rows), csv_name="detections.csv")
        folder.publish(summary, "summary.json")  # also when interrupted: what was processed is kept
    return summary


def _summary(rows: list[dict], src, video: VideoOut | None, status: str, wall_s: float,  # noqa: ANN001
             args: VisionReplayOptions) -> dict:
    found = [r["status"] in ("detecting", "tracking") and r["left_r_px"] is not None and r["right_r_px"] is not None
             for r in rows]
    first = next((i for i, f in enumerate(found) if f), None)
    after = found[first:] if first is not None else []
    totals = [r["ms_total"] for r in rows if r.get("ms_total") is not None]
    return {
        "input": str(args.input), "status": status, "frames": len(rows),
        "bad_frames": int(src.bad_frames), "decode_errors": [list(e) for e in src.errors[:50]],
        "found": int(sum(found)), "first_found_frame": None if first is None else rows[first]["frame"],
        "found_after_first": None if not after else sum(after) / len(after),
        "roi_source": "--roi" if args.roi else ("--roi-table" if args.roi_table else "references"),
        "edges": args.edges, "mean_ms_per_frame": float(np.mean(totals)) if totals else None,
        "video": None if video is None else {"file": "overlay.mp4", "writer": video.writer},
        "wall_s": round(wall_s, 3),
    }
