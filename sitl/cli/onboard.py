"""``onboard``: the vision computer as its own process, against a live autopilot."""

from __future__ import annotations

import argparse

from sitl.cli.common import add_quiet, add_sf_flags, options_from
from sitl.config.defaults import EDGE_DETECTORS


def cmd_onboard(args: argparse.Namespace) -> int:
    from sitl.config.keys import read_signing_key
    from sitl.offline.onboard_process import OnboardOptions, run_onboard

    key = read_signing_key(args.signing_key) if args.signing_key else None
    return run_onboard(options_from(args, OnboardOptions, signing_key=key))


def register(sub: argparse._SubParsersAction) -> None:
    o = sub.add_parser(
        "onboard", help="run the vision computer against a live autopilot (MAVLink UDP + video stream)",
        description="The onboard vision computer as its own process: MAVLink to the autopilot, the camera "
        "stream in, land/abort at the decision height. Exit 0 when the decision was acknowledged, 1 on "
        "timeout or refusal, 2 on bad input.",
    )
    o.add_argument("--mavlink", default="udpout:127.0.0.1:14550", help="udpout:HOST:PORT or udpin:HOST:PORT")
    o.add_argument("--video", required=True, metavar="SDP_OR_URL", help="SDP file, udp:// URL or video file")
    o.add_argument("--references", required=True, metavar="DIR", help="reference bank folder")
    o.add_argument("--intrinsics", metavar="FILE", help="JSON/YAML with K, dist (and width/height)")
    o.add_argument("--hfov", type=float, default=None, metavar="DEG", help="horizontal field of view (default 60)")
    o.add_argument("--size", default=None, metavar="WxH", help="image size (default 1280x720)")
    o.add_argument("--edges", choices=EDGE_DETECTORS, default="canny")
    add_sf_flags(o)
    o.add_argument("--lights", action="store_true",
                   help="when no reference matches a frame, find the runway from its edge-light rows (night)")
    o.add_argument("--keyframes", action="store_true",
                   help="when no reference matches a frame, match the frame of the last accepted re-detection")
    o.add_argument("--no-undistort", action="store_false", dest="undistort_edges",
                   help="with a distorted lens, fit lines to the camera's own image instead of undistorting the "
                   "edge points first (the scenario's vision.undistort_edges: false)")
    o.add_argument("--camera-pitch", type=float, default=-8.0, metavar="DEG", dest="camera_pitch",
                   help="camera boresight above the body x axis, as the scenario's camera.pitch_deg: negative "
                   "looks down (default -8)")
    o.add_argument("--decision-height", type=float, default=30.0, metavar="M", dest="decision_height")
    o.add_argument("--window", type=int, default=15, metavar="N", help="frames the decision looks back over")
    o.add_argument("--min-found-fraction", type=float, default=None, dest="min_found_fraction", metavar="F",
                   help="LAND needs the runway found in at least this share of the window (default 0.8)")
    o.add_argument("--min-confidence", type=float, default=None, dest="min_confidence", metavar="C",
                   help="LAND needs at least this mean confidence over the window (default 0.6)")
    o.add_argument("--max-offset", type=float, default=None, dest="max_offset", metavar="M",
                   help="LAND needs the lateral offset within this many metres (default 5)")
    o.add_argument("--max-heading", type=float, default=None, dest="max_heading", metavar="DEG",
                   help="LAND needs the heading error within this many degrees (default 5)")
    o.add_argument("--redetect-every", type=int, default=None, dest="redetect_every", metavar="N",
                   help="frames between feature re-detections while tracking (default 10)")
    o.add_argument("--edge-max-upscale", type=float, default=None, dest="edge_max_upscale", metavar="X",
                   help="a small runway's crop is enlarged at most this much before edges are found (default 2)")
    o.add_argument("--runway-width", type=float, default=None, dest="runway_width", metavar="M",
                   help="the runway's width in metres (from the runway data): scales the offset and the pair "
                   "selection's width check")
    o.add_argument("--signing-key", metavar="FILE", dest="signing_key",
                   help="sign with this key (32-byte file or passphrase file)")
    o.add_argument("--system-id", type=int, default=1, dest="system_id")
    o.add_argument("--target-system", type=int, default=1, dest="target_system")
    o.add_argument("--timeout", type=float, default=600.0, metavar="S", help="give up after S seconds")
    o.add_argument("--redetect-after-decision", type=int, default=10, dest="redetect_after_decision", metavar="N",
                   help="after the decision, look for a lost runway on every N-th frame only (default 10; 1: every "
                        "frame)")
    o.add_argument("--video-queue", type=int, default=8, dest="video_queue", metavar="N",
                   help="decoded frames held while the pipeline is busy (a re-detection takes longer than a "
                        "frame period); beyond N the oldest are dropped (default 8: 0.27 s at 30 fps)")
    o.add_argument("--video-timeout", type=float, default=1.0, metavar="S", dest="video_timeout",
                   help="no frame this long: video lost")
    o.add_argument("--open-timeout", type=float, default=None, metavar="S", dest="open_timeout",
                   help="wait this long for the stream to start (default: --timeout), then go on without video")
    o.add_argument("--exit-on-decision", action="store_true", dest="exit_on_decision",
                   help="leave as soon as the decision is acknowledged (default: stay until touchdown or go-around)")
    o.add_argument("--any-bank-size", action="store_true", dest="any_bank_size")
    o.add_argument("--out", metavar="DIR", help="also write detections.parquet/.csv and summary.json here")
    add_quiet(o)
    o.set_defaults(func=cmd_onboard)
