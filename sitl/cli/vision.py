"""``vision``: the onboard pipeline on a video file or a folder of stills."""

from __future__ import annotations

import argparse

from sitl.cli.common import add_quiet, add_sf_flags, options_from
from sitl.config.defaults import EDGE_DETECTORS
from sitl.errors import EXIT_OK


def cmd_vision(args: argparse.Namespace) -> int:
    from sitl.offline.vision_replay import VisionReplayOptions, run_vision

    s = run_vision(options_from(args, VisionReplayOptions))
    if not args.quiet:
        frac = "-" if s["found_after_first"] is None else f"{s['found_after_first']:.0%}"
        print(f"{s['frames']} frames ({s['bad_frames']} undecodable), runway found in {s['found']} "
              f"({frac} after the first), {s['mean_ms_per_frame'] or 0:.1f} ms/frame; "
              f"results in {args.out}/" + (f" (overlay: {s['video']['writer']})" if s["video"] else ""))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    v = sub.add_parser(
        "vision", help="run the vision pipeline on a video or a folder of images",
        description="Run the onboard vision pipeline on a video file or a folder of stills and write "
        "detections.parquet/.csv, overlay.mp4 and summary.json to --out. With --roi or --roi-table the RoI "
        "is given (the paper's evaluation of edges, Hough and Kalman) and no reference bank is needed.",
    )
    v.add_argument("input", help="video file, or folder of images (sorted by name, frame2 before frame10)")
    v.add_argument("--references", metavar="DIR", help="reference bank folder (see 'references build')")
    v.add_argument("--out", required=True, metavar="DIR", help="output folder")
    v.add_argument("--edges", choices=EDGE_DETECTORS, default="canny", help="edge detector (default canny)")
    add_sf_flags(v)
    v.add_argument("--intrinsics", metavar="FILE", help="JSON/YAML with K (3x3) and dist; default from --hfov")
    v.add_argument("--hfov", type=float, default=None, metavar="DEG", help="horizontal field of view (default 60)")
    v.add_argument("--roi", metavar="x,y,w,h", help="the RoI in every frame: a box, or 8 numbers for the polygon")
    v.add_argument("--roi-table", metavar="FILE", dest="roi_table",
                   help="CSV: frame and x,y,w,h or x1,y1,..,x4,y4 per frame")
    v.add_argument("--fps", type=float, default=None, help="frame rate for times and the overlay (default: the "
                   "video's, else 30)")
    v.add_argument("--redetect-every", type=int, default=10, metavar="K", dest="redetect_every",
                   help="re-detect every K frames")
    v.add_argument("--coast-frames", type=int, default=15, metavar="N", dest="coast_frames",
                   help="frames to coast before LOST")
    v.add_argument("--keyframes", action="store_true",
                   help="when no reference matches a frame, match the frame of the last accepted re-detection "
                   "(for banks that match a flight only now and then)")
    v.add_argument("--max-frames", type=int, default=None, metavar="N", dest="max_frames", help="stop after N frames")
    v.add_argument("--any-bank-size", action="store_true", dest="any_bank_size",
                   help="allow a bank made for another frame size")
    v.add_argument("--no-video", action="store_true", dest="no_video", help="do not write overlay.mp4")
    add_quiet(v)
    v.set_defaults(func=cmd_vision)
