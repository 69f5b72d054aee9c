"""One run, from a prepared scenario to its folder: the one path that ``runway-sitl run``, the
Python API and every sweep run take, so their folders hold the same files.

A run folder holds ``result.json`` (:class:`~sitl.sim.result.RunResult`), ``scenario.yaml`` (the
resolved scenario), ``mission.waypoints``, ``trajectory.parquet``, ``telemetry.tlog``; with the
camera ``truth.parquet``; with vision ``detections.parquet``, ``overlay.mp4`` and ``report.html``
(one page: decision, outcome, detections against the truth, trajectory); on request
``camera.mp4`` and ``trajectory.csv``. An internal error leaves ``run.log`` (the traceback) and an
error result instead, and is raised as :class:`RunCrashed` (exit 3).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from sitl.errors import EXIT_INTERNAL, InputError, elide
from sitl.output.run_folder import LOG_FILE, RunFolder
from sitl.sim.result import AnyResult, ErrorInfo, ErrorResult, RunResult, SweepInfo
from sitl.world.setup import Prepared


class RunCrashed(Exception):
    """The rig failed inside a run (not the scenario's criteria: the software). Exit code 3."""

    exit_code = EXIT_INTERNAL

    def __init__(self, message: str, log: Path | None) -> None:
        self.log = log
        super().__init__(message)


@dataclass(frozen=True)
class RunOptions:
    """What a run writes besides its result (``runway-sitl run`` flags)."""

    camera_video: bool = False  # camera.mp4: the raw camera, H.264
    overlay: bool = True  # overlay.mp4: what the vision module saw and found (with vision on)
    report: bool = True  # report.html: the one-page report (with vision on)
    csv: bool = False  # trajectory.csv besides the Parquet
    handle_signals: bool = True  # SIGINT/SIGTERM end the run cleanly, with what was flown written


@dataclass(frozen=True)
class LiveRunOptions:
    """``run --live``: this process flies and renders paced to the wall clock, serving MAVLink on
    UDP and the camera as RTP H.264; ``runway-sitl onboard`` runs as a second process."""

    mavlink_port: int = 14550
    speedup: float = 1.0
    onboard_nice: int = 10


class _StopFlag:
    """SIGINT/SIGTERM set the flag; the loop sees it at its next autopilot tick and ends the run."""

    def __init__(self) -> None:
        self.reason: str | None = None

    def __call__(self) -> str | None:
        return self.reason

    @contextlib.contextmanager
    def installed(self, enabled: bool) -> Iterator[None]:
        if not enabled or threading.current_thread() is not threading.main_thread():
            yield
            return

        def on_signal(signum: int, frame: object) -> None:
            if self.reason is not None and signum == signal.SIGINT:
                raise KeyboardInterrupt  # a second Ctrl-C: stop at once
            self.reason = signal.Signals(signum).name

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)


def run_to_folder(prep: Prepared, out_dir: str | Path, options: RunOptions = RunOptions(),
                  live=None, sweep: SweepInfo | None = None,  # noqa: ANN001 - LiveOptions
                  live_onboard: LiveRunOptions | None = None) -> RunResult:
    """Fly ``prep`` and write its folder. ``live``: a ``sitl.sim.runner.LiveOptions`` (the
    ``autopilot`` command: MAVLink on UDP for outside peers, paced to the wall clock);
    ``live_onboard``: live mode with the onboard module as a second process. Raises InputError for
    an output folder that cannot be written (before anything is flown) and :class:`RunCrashed`
    for an internal error (its traceback in ``run.log``)."""
    folder = RunFolder(out_dir)
    stop = _StopFlag()
    t0 = time.perf_counter()
    try:
        with stop.installed(options.handle_signals):
            if live_onboard is not None:
                result = _fly_live_and_stage(prep, folder, options, live_onboard, stop)
            else:
                result = _fly_and_stage(prep, folder, options, live, stop)
        if sweep is not None:
            result = result.with_sweep(sweep.model_copy(update={"wall_s": round(time.perf_counter() - t0, 3)}))
        folder.publish(result)
        return result
    except InputError:
        folder.discard()
        raise
    except Exception as exc:
        log = crash_folder(folder, prep, exc, sweep)
        raise RunCrashed(f"{type(exc).__name__}: {elide(str(exc), 200)}", log) from exc
    finally:
        folder.discard()


def crash_folder(folder: RunFolder, prep: Prepared | None, exc: BaseException, sweep: SweepInfo | None) -> Path | None:
    """Publish what a crashed run leaves: the traceback in ``run.log`` and an error result."""
    text = "".join(traceback.format_exception(exc))
    try:
        folder.write_text(LOG_FILE, text)
        err = ErrorResult(scenario=prep.scenario.name if prep else None, seed=prep.scenario.seed if prep else None,
                          error=ErrorInfo(kind="internal", message=f"{type(exc).__name__}: {elide(str(exc), 300)}",
                                          log=LOG_FILE), sweep=sweep)
        return folder.publish(err) / LOG_FILE
    except Exception:  # noqa: BLE001 - the folder itself failed: nothing more to save
        return None


def _fly_and_stage(prep: Prepared, folder: RunFolder, options: RunOptions, live, stop: _StopFlag) -> RunResult:  # noqa: ANN001
    from sitl.sim.closed_loop import fly

    sc = prep.scenario
    overlay = folder.path("overlay.mp4") if options.overlay and sc.vision.enabled else None
    flown = fly(prep, video_path=folder.path("camera.mp4") if options.camera_video else None,
                tlog_path=folder.path("telemetry.tlog"), live=live, overlay_path=overlay, stop_requested=stop)
    stage_flown(folder, prep, flown, csv=options.csv)
    if options.report and flown.seat is not None:
        from sitl.evaluation.run_report import run_report_html

        folder.write_text("report.html", run_report_html(flown.result, folder.staging, flown.seat.stills))
    return flown.result


def _fly_live_and_stage(prep: Prepared, folder: RunFolder, options: RunOptions, lo: LiveRunOptions,
                        stop: _StopFlag) -> RunResult:
    import tempfile

    from sitl.sim.live import run_live

    with tempfile.TemporaryDirectory(prefix="runway-sitl-live-") as scratch:  # removed on every exit path
        lr = run_live(prep, Path(scratch), tlog_path=folder.path("telemetry.tlog"), mavlink_port=lo.mavlink_port,
                      speedup=lo.speedup, onboard_nice=lo.onboard_nice, stop_requested=stop)
    stage_flown(folder, prep, lr.flown, csv=options.csv)
    assert lr.flown.result is not None
    return lr.flown.result


def stage_flown(folder: RunFolder, prep: Prepared, flown, csv: bool = False) -> None:  # noqa: ANN001 - a Flown
    """Stage every table of a flown run: trajectory, mission, resolved scenario, truth, detections."""
    import yaml

    from autopilot_stub.mission import save_mission
    from sitl.output.tables import table_from_columns

    table = table_from_columns(flown.record.trajectory)
    folder.write_table("trajectory.parquet", table, csv_name="trajectory.csv" if csv else None)
    folder.write_with("mission.waypoints", lambda p: save_mission(flown.record.mission, p))
    folder.write_text("scenario.yaml", yaml.safe_dump(prep.scenario.model_dump(mode="json"), sort_keys=False))
    if flown.recorder is not None:
        truth = flown.recorder.truth_table()
        if truth and any(truth.values()):
            folder.write_table("truth.parquet", truth)
    if flown.seat is not None:
        cols = flown.seat.detection_columns()
        if cols:
            folder.write_table("detections.parquet", cols)
    if not folder.path("telemetry.tlog").exists():
        folder.path("telemetry.tlog").touch()


def error_result(exc: BaseException, prep: Prepared | None = None) -> AnyResult:
    kind = "input" if isinstance(exc, InputError) else "internal"
    msg = exc.one_line() if isinstance(exc, InputError) else f"{type(exc).__name__}: {elide(str(exc), 300)}"
    return ErrorResult(scenario=prep.scenario.name if prep else None, seed=prep.scenario.seed if prep else None,
                       error=ErrorInfo(kind=kind, message=msg))


def summary_text(r: RunResult, out_dir: Path | None = None) -> str:
    """What the terminal shows after a run: the vision decision and its reasons, then the outcome,
    the touchdown or go-around, and every criterion."""
    lines = [f"{r.scenario} at {r.runway.airport} {r.runway.designator}"]
    if r.vision is not None:
        d = r.vision.get("decision") or {}
        cmd = r.vision.get("command") or {}
        if d:
            sent = f" ({cmd['command']} sent, {cmd.get('result') or 'not acknowledged'})" if cmd.get("command") else ""
            lines.append(f"  decision: {str(d.get('action')).upper()} at {d.get('height_m', float('nan')):.1f} m{sent}")
            if d.get("found_fraction") is not None:
                lines.append(f"    - runway found in {d['found_fraction']:.0%} of the decision window, mean confidence "
                             f"{d.get('mean_confidence') or 0.0:.2f}")
            if d.get("lateral_offset_m") is not None:
                lines.append(f"    - lateral offset {d['lateral_offset_m']:+.2f} m, heading error "
                             f"{d.get('heading_error_deg') or 0.0:+.2f} deg")
            lines.extend(f"    - {why}" for why in d.get("reasons", []))
        else:
            lines.append("  decision: none (the vision module never decided)")
    lines.append(f"  outcome: {r.outcome.upper()} ({r.reason})")
    td = r.touchdown
    if td:
        lines.append(
            f"  touchdown {td['along_track_m']:.1f} m past the threshold, {td['cross_track_m']:+.2f} m from the "
            f"centreline, sink {td['sink_rate_m_s']:.2f} m/s, {td['airspeed_m_s']:.1f} m/s airspeed"
        )
    gs = r.glideslope
    if gs.get("deviation_deg_rms") is not None:
        lines.append(f"  glideslope {gs['glideslope_deg']:.1f} deg tracked to {gs['deviation_deg_rms']:.3f} deg RMS "
                     f"(max {gs['deviation_deg_max']:.3f})")
    ga = r.go_around
    if ga:
        lines.append(f"  go-around at {ga['height_m']:.1f} m, lowest {ga['min_height_after_m']:.1f} m, "
                     f"climbed to {ga['max_height_after_m']:.0f} m, touched down: {ga['touched_down']}")
    for c in r.criteria:
        lines.append(f"  [{'PASS' if c.passed else 'FAIL'}] {c.name}: {c.actual} (expected {c.expected})")
    tail = f"  {r.sim_time_s:.0f} s simulated"
    if out_dir is not None:
        tail += f"; results in {out_dir}/"
    lines.append(tail)
    return "\n".join(lines)
