"""``runway-sitl``: the user's entry point.

Exit codes: 0 the run finished and its criteria held (or it had none); 1 a criterion failed;
2 bad input (a one-line error naming the file, the field and what was expected; nothing written).
"""

from __future__ import annotations

import argparse
import hashlib
import re
import shutil
import tempfile
from pathlib import Path

import yaml

from sitl.cli_common import EXIT_CRITERIA_FAILED, EXIT_INPUT, EXIT_OK, dispatch, new_parser  # noqa: F401
from sitl.errors import InputError


def _parse_set(values: list[str]) -> dict:
    out = {}
    for item in values:
        if "=" not in item:
            raise InputError("--set", item, "expected KEY=VALUE, e.g. --set wind.crosswind_kt=10")
        key, raw = item.split("=", 1)
        # "05" is a runway designator, not the number 5 (YAML would read it as an integer)
        out[key.strip()] = raw.strip() if re.fullmatch(r"\s*0\d+\s*", raw) else yaml.safe_load(raw)
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from sitl.runner import prepare

    prep = prepare(args.scenario, _parse_set(args.set))  # all validation happens here
    scratch = Path(tempfile.mkdtemp(prefix="runway-sitl-"))
    try:
        return _run_and_write(args, prep, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def read_signing_key(path: str) -> bytes:
    """A 32-byte binary key file, or a text file holding a passphrase (its SHA-256 is the key, as
    MAVProxy's ``signing setup PASSPHRASE`` derives it)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(path, "--signing-key", "no such file")
    raw = p.read_bytes()
    if len(raw) == 32:
        return raw
    text = raw.decode("utf-8", errors="strict").strip() if raw else ""
    if not text:
        raise InputError(path, "--signing-key", "expected a 32-byte key or a passphrase, the file is empty")
    return hashlib.sha256(text.encode()).digest()


def cmd_autopilot(args: argparse.Namespace) -> int:
    from sitl.runner import LiveOptions, prepare

    prep = prepare(args.scenario, _parse_set(args.set))
    key = read_signing_key(args.signing_key) if args.signing_key else None
    live = LiveOptions(host=args.host, port=args.port, signing_key=key, speedup=args.speedup)
    if not args.quiet:
        print(f"autopilot: MAVLink on udp {args.host}:{args.port} (connect with udpout:{args.host}:{args.port})"
              + (", signing on" if key else ""), flush=True)
    scratch = Path(tempfile.mkdtemp(prefix="runway-sitl-"))
    try:
        return _run_and_write(args, prep, scratch, live)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _run_and_write(args: argparse.Namespace, prep, scratch: Path, live=None) -> int:
    from autopilot_stub.mission import save_mission
    from sitl.closed_loop import fly
    from sitl.results import table_from_columns, write_csv, write_parquet, write_run_folder

    tlog = scratch / "telemetry.tlog"
    video = bool(getattr(args, "video", False))
    if getattr(args, "live", False):
        from sitl.live import run_live

        if not 0 <= args.onboard_nice <= 19:
            raise InputError("--onboard-nice", str(args.onboard_nice), "must be 0..19 (a niceness increment)")

        lr = run_live(prep, scratch, tlog_path=tlog, mavlink_port=args.mavlink_port, speedup=args.speedup,
                      onboard_nice=args.onboard_nice)
        flown = lr.flown
        flown.output.result["live"] = {"onboard": lr.onboard, "frames_streamed": lr.frames_sent,
                                       "handover_ms_median": lr.send_latency_ms_median,
                                       "encode_ms_median": lr.encode_ms_median,
                                       "latency": lr.latency_summary(),
                                       "onboard_log_tail": lr.onboard_log.splitlines()[-20:]}
        live = "live"
    else:
        flown = fly(prep, video_path=scratch / "camera.mp4" if video else None, tlog_path=tlog, live=live)
    out, recorder = flown.output, flown.recorder
    table = table_from_columns(out.trajectory)
    writers = {
        "trajectory.parquet": lambda p: write_parquet(table, p),
        "mission.waypoints": lambda p: save_mission(out.mission, p),
        "scenario.yaml": lambda p: p.write_text(
            yaml.safe_dump(prep.scenario.model_dump(mode="json"), sort_keys=False), encoding="utf-8"
        ),
    }
    if getattr(args, "csv", False):
        writers["trajectory.csv"] = lambda p: write_csv(table, p)
    writers["telemetry.tlog"] = lambda p: shutil.copyfile(tlog, p)
    if recorder is not None:
        truth = table_from_columns(recorder.truth_table())
        writers["truth.parquet"] = lambda p: write_parquet(truth, p)
    if flown.video is not None:
        writers["camera.mp4"] = lambda p: shutil.move(str(flown.video), p)
    if flown.seat is not None:
        cols = flown.seat.detection_columns()
        if cols:
            det_table = table_from_columns(cols)
            writers["detections.parquet"] = lambda p: write_parquet(det_table, p)
    default_name = prep.scenario.name + ("-live" if live is not None else "")
    out_dir = Path(args.out) if args.out else Path("runs") / default_name
    write_run_folder(out_dir, writers, out.result)
    if not args.quiet:
        print(summary(out.result, out.stats.real_time_factor, out_dir))
    return EXIT_OK if out.result["passed"] else EXIT_CRITERIA_FAILED


def summary(r: dict, rtf: float, out_dir: Path) -> str:
    rw = r["runway"]
    lines = [f"{r['scenario']}: {r['outcome'].upper()} ({r['reason']}) at {rw['airport']} {rw['designator']}"]
    td = r["touchdown"]
    if td:
        lines.append(
            f"  touchdown {td['along_track_m']:.1f} m past the threshold, {td['cross_track_m']:+.2f} m from the "
            f"centreline, sink {td['sink_rate_m_s']:.2f} m/s, {td['airspeed_m_s']:.1f} m/s airspeed"
        )
    gs = r["glideslope"]
    if gs.get("deviation_deg_rms") is not None:
        lines.append(
            f"  glideslope {gs['glideslope_deg']:.1f} deg tracked to {gs['deviation_deg_rms']:.3f} deg RMS "
            f"(max {gs['deviation_deg_max']:.3f})"
        )
    ga = r["go_around"]
    if ga:
        lines.append(
            f"  go-around at {ga['height_m']:.1f} m, lowest {ga['min_height_after_m']:.1f} m, "
            f"climbed to {ga['max_height_after_m']:.0f} m, touched down: {ga['touched_down']}"
        )
    for c in r["criteria"]:
        lines.append(f"  [{'PASS' if c['passed'] else 'FAIL'}] {c['name']}: {c['actual']} (expected {c['expected']})")
    lines.append(f"  {r['sim_time_s']:.0f} s simulated at {rtf:.0f}x real time; results in {out_dir}/")
    return "\n".join(lines)


def cmd_sweep(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from sitl.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.sweep)  # every run validated before the first starts
    if args.executor == "dask" and not args.scheduler:
        raise InputError("--scheduler", "", "the dask executor needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    out_dir = Path(args.out) if args.out else Path("runs") / "sweeps" / sweep.name
    columns = [TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TextColumn("failed {task.fields[failed]} running {task.fields[running]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*columns, disable=args.quiet, transient=False) as bar:
        task = bar.add_task(sweep.name, total=len(sweep.runs), failed=0, running=0)

        def on_progress(p) -> None:
            bar.update(task, completed=p.done + p.skipped, failed=p.failed, running=p.running)

        summary = run_sweep(sweep, out_dir, workers=args.workers, executor=args.executor,
                            scheduler=args.scheduler, on_progress=on_progress)
        bar.update(task, completed=len(sweep.runs))
    if not args.quiet:
        print(f"{sweep.name}: {summary['runs']} runs ({summary['ran']} run now, {summary['skipped']} already done), "
              f"{summary['passed']} passed, {summary['failed_criteria']} failed criteria, {summary['errors']} errors; "
              f"{summary['wall_s']:.1f} s; results in {out_dir}/ (results.parquet, results.csv, summary.json, "
              f"junit.xml)")
    return EXIT_OK if summary["errors"] == 0 and summary["failed_criteria"] == 0 else EXIT_CRITERIA_FAILED


def cmd_scenarios(args: argparse.Namespace) -> int:
    from sitl.scenario import shipped_scenarios

    for name, desc in shipped_scenarios():
        print(f"{name:<24} {desc}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser, sub = new_parser("Software-in-the-loop rig for vision-led autonomous landing of fixed-wing UAVs.")
    run = sub.add_parser(
        "run", help="fly a scenario end to end and write its result folder",
        description="Fly a scenario in lockstep (JSBSim + autopilot) and write result.json, "
        "trajectory.parquet, the mission and the resolved scenario to --out. "
        "Exit 0 when the scenario's criteria hold, 1 when one fails, 2 on bad input.",
    )
    run.add_argument("scenario", help="scenario YAML file, or the name of a shipped one (see 'scenarios')")
    run.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario name>)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario field, e.g. --set approach.glideslope_deg=8 (repeatable)")
    run.add_argument("--csv", action="store_true", help="also write trajectory.csv")
    run.add_argument("--live", action="store_true",
                     help="live mode: this process flies and renders in real time, serving MAVLink on UDP and "
                     "the camera as RTP H.264 on UDP 5600; `runway-sitl onboard` runs as a second process")
    run.add_argument("--mavlink-port", type=int, default=14550, help="live mode: MAVLink UDP port (default 14550)")
    run.add_argument("--speedup", type=float, default=1.0, help="live mode: simulated seconds per wall second")
    run.add_argument("--onboard-nice", type=int, default=10, dest="onboard_nice", metavar="N",
                     help="live mode: niceness of the onboard process, below the simulator's (default 10; 0: equal)")
    run.add_argument("--video", action="store_true",
                     help="render the camera (scenario camera settings) and write camera.mp4 (H.264) and "
                     "truth.parquet, the per-frame ground truth")
    run.add_argument("--quiet", action="store_true", help="print nothing on success")
    run.set_defaults(func=cmd_run)
    ap = sub.add_parser(
        "autopilot", help="fly a scenario in real time with MAVLink on UDP (for a ground station or onboard module)",
        description="The autopilot stub as its own process: JSBSim paced to the wall clock, MAVLink 2 on a UDP "
        "port (it answers every peer that sends to it: connect with udpout:HOST:PORT). Writes the run folder "
        "at the end, as 'run' does.",
    )
    ap.add_argument("scenario", help="scenario YAML file or shipped scenario name")
    ap.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=14550, help="UDP port (default 14550)")
    ap.add_argument("--signing-key", metavar="FILE", help="accept only commands signed with this key "
                    "(32-byte file, or a passphrase file)")
    ap.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    ap.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario name>-live)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    ap.add_argument("--quiet", action="store_true")
    ap.set_defaults(func=cmd_autopilot)
    sw = sub.add_parser("sweep", help="run a batch: a base scenario over axes (grid or random)",
                        description="Run every combination of a sweep file's axes; results are written as "
                        "each run finishes, finished runs are skipped on a rerun, failed runs are recorded. "
                        "Exit 0 when every run passed its criteria.")
    sw.add_argument("sweep", help="sweep YAML file, or the name of one in scenarios/sweeps/")
    sw.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    sw.add_argument("--executor", choices=["local", "dask"], default="local")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address, with --executor dask")
    sw.add_argument("--out", metavar="DIR", help="output folder (default runs/sweeps/<name>)")
    sw.add_argument("--quiet", action="store_true")
    sw.set_defaults(func=cmd_sweep)
    from sitl import cli_edges, cli_onboard, cli_references, cli_report, cli_scenes, cli_vision

    for module in (cli_scenes, cli_references, cli_vision, cli_onboard, cli_edges, cli_report):
        module.add_subcommands(sub)
    sc = sub.add_parser("scenarios", help="list the shipped scenarios")
    sc.set_defaults(func=cmd_scenarios)
    return parser


def main(argv: list[str] | None = None) -> int:
    return dispatch(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
