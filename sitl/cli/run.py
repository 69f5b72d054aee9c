"""``run``, ``autopilot`` and ``scenarios``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from sitl.cli.common import add_gl_device, add_quiet, add_set
from sitl.errors import EXIT_CRITERIA_FAILED, EXIT_OK, InputError

DEFAULT_SCENARIO = "default"


def _port(value: int, option: str) -> int:
    if not 1 <= value <= 65535:
        raise InputError(option, str(value), "must be a UDP port, 1..65535")
    return value


def _host(value: str, option: str) -> str:
    import ipaddress
    import socket

    try:
        ipaddress.ip_address(value)
        return value
    except ValueError:
        pass
    try:
        socket.getaddrinfo(value, None, socket.AF_INET)
    except (socket.gaierror, UnicodeError):
        raise InputError(option, value, "not an IP address or a host name this machine resolves") from None
    return value


def _speedup(value: float) -> float:
    if not (math.isfinite(value) and 0.01 <= value <= 1000.0):
        raise InputError("--speedup", str(value), "must be a finite number between 0.01 and 1000")
    return value


def _out_dir(args: argparse.Namespace, name: str, live: bool) -> Path:
    from sitl.config.names import default_run_dir

    return Path(args.out) if args.out else default_run_dir(name, live)


def cmd_run(args: argparse.Namespace) -> int:
    from sitl.config.overrides import parse_set
    from sitl.runs import LiveRunOptions, RunOptions, run_to_folder, summary_text
    from sitl.world.setup import prepare

    if args.live and args.camera_video:
        raise InputError("--camera-video", "", "cannot be combined with --live (live mode streams the camera as "
                         "RTP H.264 instead; record it on the receiving side)")
    live = None
    if args.live:
        if not 0 <= args.onboard_nice <= 19:
            raise InputError("--onboard-nice", str(args.onboard_nice), "must be 0..19 (a niceness increment)")
        live = LiveRunOptions(_port(args.mavlink_port, "--mavlink-port"), _speedup(args.speedup), args.onboard_nice)
    prep = prepare(args.scenario, parse_set(args.set))  # all validation happens here
    out = _out_dir(args, prep.scenario.name, live is not None)
    opts = RunOptions(camera_video=args.camera_video, overlay=not args.no_overlay, report=not args.no_report,
                      csv=args.csv)
    result = run_to_folder(prep, out, opts, live_onboard=live)
    if not args.quiet:
        print(summary_text(result, out))
    return EXIT_OK if result.passed else EXIT_CRITERIA_FAILED


def cmd_autopilot(args: argparse.Namespace) -> int:
    from sitl.config.keys import read_signing_key
    from sitl.config.overrides import parse_set
    from sitl.runs import RunOptions, run_to_folder, summary_text
    from sitl.sim.runner import LiveOptions
    from sitl.world.setup import prepare

    port = _port(args.mavlink_port, "--mavlink-port")
    host = _host(args.mavlink_host, "--mavlink-host")
    speedup = _speedup(args.speedup)
    prep = prepare(args.scenario, parse_set(args.set))
    key = read_signing_key(args.signing_key) if args.signing_key else None
    out = _out_dir(args, prep.scenario.name, True)
    live = LiveOptions(host=host, port=port, signing_key=key, speedup=speedup)
    if not args.quiet:
        print(f"autopilot: MAVLink on udp {host}:{port} (connect with udpout:{host}:{port})"
              + (", signing on" if key else ""), flush=True)
    result = run_to_folder(prep, out, RunOptions(report=False, overlay=False), live=live)
    if not args.quiet:
        print(summary_text(result, out))
    return EXIT_OK if result.passed else EXIT_CRITERIA_FAILED


def cmd_scenarios(args: argparse.Namespace) -> int:
    from sitl.config.scenario import shipped_scenarios

    for name, desc in shipped_scenarios():
        print(f"{name:<24} {desc}")
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser(
        "run", help="fly a scenario end to end (closed loop) and write its run folder",
        description="Fly a scenario in lockstep: JSBSim and the autopilot, and when the scenario enables them the "
        "camera and the vision module deciding land or go-around at the decision height. Writes result.json, "
        "trajectory.parquet, the telemetry log, the mission and the resolved scenario to --out; with vision also "
        "detections.parquet, truth.parquet, overlay.mp4 and report.html. Without a scenario, runs the default "
        "closed-loop scenario. Exit 0 when every criterion holds, 1 when one fails, 2 on bad input, 3 on an "
        "internal error.",
    )
    run.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                     help="scenario YAML file, or the name of a shipped one (see 'scenarios'; default: default)")
    run.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario name>)")
    add_set(run)
    run.add_argument("--csv", action="store_true", help="also write trajectory.csv")
    run.add_argument("--camera-video", action="store_true", dest="camera_video",
                     help="render the camera even without vision and write camera.mp4 (H.264) and truth.parquet")
    run.add_argument("--no-overlay", action="store_true", dest="no_overlay", help="with vision: skip overlay.mp4")
    run.add_argument("--no-report", action="store_true", dest="no_report", help="with vision: skip report.html")
    run.add_argument("--live", action="store_true",
                     help="live mode: this process flies and renders in real time, serving MAVLink on UDP and "
                     "the camera as RTP H.264 on UDP 5600; `runway-sitl onboard` runs as a second process")
    run.add_argument("--mavlink-port", type=int, default=14550, dest="mavlink_port",
                     help="live mode: MAVLink UDP port (default 14550)")
    run.add_argument("--speedup", type=float, default=1.0, help="live mode: simulated seconds per wall second")
    run.add_argument("--onboard-nice", type=int, default=10, dest="onboard_nice", metavar="N",
                     help="live mode: niceness of the onboard process, below the simulator's (default 10; 0: equal)")
    add_quiet(run)
    add_gl_device(run)
    run.set_defaults(func=cmd_run)

    ap = sub.add_parser(
        "autopilot", help="fly a scenario in real time with MAVLink on UDP (for a ground station or onboard module)",
        description="The autopilot stub as its own process: JSBSim paced to the wall clock, MAVLink 2 on a UDP "
        "port (it answers every peer that sends to it: connect with udpout:HOST:PORT). Writes the run folder "
        "at the end, as 'run' does.",
    )
    ap.add_argument("scenario", help="scenario YAML file or shipped scenario name")
    ap.add_argument("--mavlink-host", default="127.0.0.1", dest="mavlink_host",
                    help="address to listen on (default 127.0.0.1)")
    ap.add_argument("--mavlink-port", type=int, default=14550, dest="mavlink_port", help="UDP port (default 14550)")
    ap.add_argument("--signing-key", metavar="FILE", help="accept only commands signed with this key "
                    "(32-byte file, or a passphrase file)")
    ap.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    ap.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario name>-live)")
    add_set(ap)
    add_quiet(ap)
    ap.set_defaults(func=cmd_autopilot)

    sc = sub.add_parser("scenarios", help="list the shipped scenarios")
    sc.set_defaults(func=cmd_scenarios)
