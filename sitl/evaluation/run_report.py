"""The one-page report of a run with vision: what the module decided and why, how the flight
ended, how its detections compare with the ground truth frame by frame, and the trajectory.

Self-contained HTML (plots and overlay stills embedded as PNG); scored with the same metrics as
the sweep report (:mod:`sitl.evaluation.metrics`, the paper's tolerance: 1 % of the image
diagonal, 3 degrees).
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from sitl.evaluation import metrics as mx
from sitl.evaluation.report import fmt_value, png_base64
from sitl.sim.result import RunResult

TOLERANCE = mx.Tolerance()


def _read(folder: Path, name: str) -> dict[str, list] | None:
    p = folder / name
    if not p.is_file():
        return None
    import pyarrow.parquet as pq

    return pq.read_table(p).to_pydict()


def _img(b64: str, alt: str, width: str = "100%") -> str:
    return f'<img alt="{html.escape(alt)}" style="max-width:{width}" src="data:image/png;base64,{b64}">'


def _still(rgb: np.ndarray) -> str:
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    return base64.b64encode(buf.tobytes()).decode("ascii") if ok else ""


def _fmt(v: Any, digits: int = 2) -> str:
    return html.escape(fmt_value(v, digits))


def detections_plot(fm: dict[str, np.ndarray], traj: dict[str, list] | None, decision_t: float | None) -> str:
    """Per frame, against time: status and sideline correctness; estimated vs true cross-track."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 5.2))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t = fm["time_s"]
    for i, side in enumerate(mx.SIDES):
        y = np.full(t.shape, i + 1.0)
        ok, pred, gt = fm[f"{side}_correct"], fm[f"{side}_pred"], fm[f"{side}_gt"]
        ax1.scatter(t[ok], y[ok], s=8, c="tab:green", label="correct" if i == 0 else None)
        ax1.scatter(t[pred & ~ok], y[pred & ~ok], s=8, c="tab:red", label="wrong" if i == 0 else None)
        ax1.scatter(t[gt & ~pred], y[gt & ~pred], s=8, c="0.7", label="missed" if i == 0 else None)
    ax1.set_yticks([1, 2], [f"{s} sideline" for s in mx.SIDES])
    ax1.set_ylim(0.5, 2.5)
    ax1.legend(loc="upper left", fontsize=8, ncol=3)
    ax1.set_title("Sidelines per frame against the ground truth (1 % of the diagonal, 3°)")
    est = fm.get("cross_track_est_m")
    true = fm.get("cross_track_true_m")
    if est is not None and true is not None:
        ax2.plot(t, true, color="k", lw=1, label="true cross-track")
        ax2.plot(t, est, ".", ms=3, color="tab:blue", label="vision: lateral offset")
        ax2.set_ylabel("m (right +)")
        ax2.legend(loc="upper left", fontsize=8)
    for ax in (ax1, ax2):
        if decision_t is not None:
            ax.axvline(decision_t, color="tab:purple", ls="--", lw=1)
    ax2.set_xlabel("simulated time (s)")
    return png_base64(fig)


def trajectory_plot(traj: dict[str, list], result: RunResult, aim_point_m: float = 0.0) -> str:
    """Vertical profile and plan view in the runway frame, with the glide path and the runway."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    along = np.asarray(traj["along_track_m"], float)
    cross = np.asarray(traj["cross_track_m"], float)
    height = np.asarray(traj["height_m"], float)
    fig = Figure(figsize=(9, 5.2))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(along, height, color="tab:blue", lw=1.2, label="flown")
    gs = result.glideslope.get("glideslope_deg")
    aim = aim_point_m
    if gs:
        x = np.linspace(min(along.min(), 0.0), aim, 50)
        ax1.plot(x, (aim - x) * math.tan(math.radians(gs)), "--", color="0.4", lw=1, label=f"{gs:.1f}° glide path")
    ax1.axhline(0, color="k", lw=0.8)
    ax1.set_ylabel("height above threshold (m)")
    ax1.legend(loc="upper right", fontsize=8)
    rw = result.runway
    ax2.add_patch(Rectangle((0, -rw.width_m / 2), rw.length_m, rw.width_m, color="0.85", zorder=0))
    ax2.plot(along, cross, color="tab:blue", lw=1.2)
    if result.touchdown:
        td = result.touchdown
        ax2.plot([td["along_track_m"]], [td["cross_track_m"]], "x", color="tab:red", ms=8, label="touchdown")
        ax2.legend(loc="upper right", fontsize=8)
    ax2.set_ylabel("cross-track (m, right +)")
    ax2.set_xlabel("along-track from the threshold (m)")
    return png_base64(fig)


def _frame_scores(folder: Path, result: RunResult) -> dict[str, np.ndarray] | None:
    det, truth = _read(folder, "detections.parquet"), _read(folder, "truth.parquet")
    cam = result.camera
    if det is None or truth is None or cam is None:
        return None
    traj = _read(folder, "trajectory.parquet")
    if traj is not None and "time_s" in truth:
        heading = result.runway.heading_deg
        truth["heading_error_deg"] = mx.true_heading_error_deg(truth["time_s"], traj, heading).tolist()
    fm = mx.frame_metrics(det, truth, cam.width_px, cam.height_px, TOLERANCE)
    _, joined, _ = mx._join(det, truth)  # noqa: SLF001 - the same join the scores use
    fm["cross_track_est_m"] = joined.get("lateral_offset_m", np.full(len(fm["time_s"]), np.nan))
    fm["cross_track_true_m"] = np.asarray(truth.get("cross_track_m", [np.nan] * len(fm["time_s"])), float)
    return fm


def _aim_point(folder: Path) -> float:
    """Where the scenario's glide path meets the runway (its resolved scenario.yaml)."""
    import yaml

    p = folder / "scenario.yaml"
    doc = yaml.safe_load(p.read_text(encoding="utf-8")) if p.is_file() else {}
    return float(((doc or {}).get("approach") or {}).get("aim_point_m", 0.0) or 0.0)


def run_report_html(result: RunResult, folder: Path, stills: dict[str, np.ndarray] | None = None) -> str:
    """The page for the run whose tables are in ``folder``."""
    fm = _frame_scores(Path(folder), result)
    traj = _read(Path(folder), "trajectory.parquet")
    vision = result.vision or {}
    decision = vision.get("decision") or {}
    d_t = decision.get("time_s")
    scores = None
    if fm is not None:
        scores = {"accuracy_pct": mx.sideline_accuracy(fm), "f1": mx.f1_score(fm),
                  "frames": int(len(fm["time_s"])),
                  "found": int(np.sum(fm["found"])), "visible": int(np.sum(fm["runway_visible"]))}
    rw = result.runway
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(result.scenario)}: {html.escape(result.outcome)}</title>",
        "<style>body{font-family:sans-serif;max-width:1000px;margin:1em auto;color:#222}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}"
        ".pass{color:#080}.fail{color:#b00}.stills img{width:32%;margin-right:1%}</style></head><body>",
        f"<h1>{html.escape(result.scenario)} — {html.escape(rw.airport)} {html.escape(rw.designator)}</h1>",
        f"<p><b>Decision:</b> {_fmt((decision.get('action') or 'none').upper())}"
        + (f" at {_fmt(decision.get('height_m'), 1)} m" if decision.get("height_m") is not None else "")
        + (f" — {html.escape('; '.join(decision.get('reasons', [])))}" if decision.get("reasons") else "") + "</p>",
        f"<p><b>Outcome:</b> {html.escape(result.outcome.upper())} ({html.escape(result.reason)}); "
        f"{'all criteria held' if result.passed else 'a criterion failed'}.</p>",
        "<table><tr><th>criterion</th><th>expected</th><th>actual</th><th></th></tr>"
        + "".join(f"<tr><td>{html.escape(c.name)}</td><td>{_fmt(c.expected)}</td><td>{_fmt(c.actual)}</td>"
                  f"<td class='{'pass' if c.passed else 'fail'}'>{'PASS' if c.passed else 'FAIL'}</td></tr>"
                  for c in result.criteria) + "</table>",
    ]
    if result.touchdown:
        td = result.touchdown
        parts.append(f"<p>Touchdown {td['along_track_m']:.1f} m past the threshold, {td['cross_track_m']:+.2f} m from "
                     f"the centreline, sink {td['sink_rate_m_s']:.2f} m/s.</p>")
    if stills:
        parts.append("<h2>What the camera saw</h2><div class='stills'>"
                     + "".join(_img(_still(img), name, "32%") for name, img in stills.items()) + "</div>"
                     f"<p>{', '.join(stills)} frames with the module's RoI, sidelines and centreline drawn; the whole "
                     "run is in overlay.mp4.</p>")
    parts.append("<h2>Detections against the ground truth</h2>")
    if fm is None:
        parts.append("<p>No detections or ground truth in this run.</p>")
    else:
        parts.append(f"<p>{scores['found']} of {scores['frames']} frames with the runway found "
                     f"({scores['visible']} with it in view); sideline accuracy {_fmt(scores['accuracy_pct'], 1)} %, "
                     f"F1 {_fmt(scores['f1'], 3)} at the paper's tolerance.</p>")
        parts.append(_img(detections_plot(fm, traj, d_t), "detections against truth"))
    if traj is not None and traj.get("along_track_m"):
        plot = trajectory_plot(traj, result, _aim_point(Path(folder)))
        parts.append("<h2>Trajectory</h2>" + _img(plot, "trajectory"))
    parts.append(f"<p style='color:#888'>seed {result.seed}; {result.sim_time_s:.1f} s simulated; "
                 f"{result.camera.frames if result.camera else 0} camera frames.</p></body></html>")
    return "\n".join(parts)
