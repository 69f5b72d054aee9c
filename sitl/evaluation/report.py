"""The report of a sweep (or of one run): one self-contained HTML page, plots embedded as PNG.

``build_report(results, out_dir)`` reads a sweep output folder (``runs/<run_id>/result.json``,
each ``{"overrides", "wall_s", "result"}``) or a single run folder (``result.json`` being the
result itself), scores every run (``sitl.evaluation.metrics``) and writes ``out_dir/report.html`` and
``out_dir/metrics.json``, each atomically.

What a run folder may hold besides ``result.json``, and what it is used for:

* ``scenario.yaml`` (the resolved scenario): the run's settings. Without it (sweep runs) the
  settings come from the shipped scenario named in the result plus the run's overrides, else
  from the overrides alone; the page says which.
* ``detections.parquet|csv`` (``Detection.as_record()`` rows, best with a ``frame`` column naming
  the camera frame each came from) and ``truth.parquet|csv`` (``sitl.bridges.frames.TRUTH_COLUMNS``): the
  vision scores; the image size comes from the result's ``camera`` block or the scenario.
  ``trajectory.parquet`` adds the true heading error.

The vision settings are looked up under the keys in ``EDGE_KEYS`` and ``REFERENCE_KEYS``, in the
scenario, the overrides, or the result's ``vision`` block. A section whose data is absent says
"no data in these results" and why; nothing is made up.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from sitl.errors import InputError
from sitl.evaluation import metrics as mx
from sitl.output.atomic import atomic_write

RESULT_FILE = "result.json"
DETECTION_FILES = ("detections.parquet", "detections.csv")
TRUTH_FILES = ("truth.parquet", "truth.csv")
TRAJECTORY_FILES = ("trajectory.parquet", "trajectory.csv")
EDGE_KEYS = ("vision.edges.method", "vision.edge_detector", "vision.edges", "edges.method", "edge_detector")
REFERENCE_KEYS = ("vision.n_references", "vision.references.count", "vision.reference_count", "vision.references",
                  "n_references")
NO_DATA = "no data in these results"
DEFAULT_TOLERANCE = mx.Tolerance()
DEFAULT_SIZE_PX = (1280, 720)  # sitl.config.scenario.Camera's defaults, when the run does not say


@dataclass
class Run:
    """One run of the results, scored."""

    run_id: str
    folder: Path
    overrides: dict[str, Any]
    result: dict[str, Any]
    wall_s: float | None
    settings: dict[str, Any]
    flight: dict[str, Any]
    vision: dict[str, Any] | None = None
    latency_ms: dict[str, np.ndarray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


# Loading --------------------------------------------------------------------------------------


def run_folders(results: str | Path) -> tuple[str, list[Path]]:
    """("sweep" or "run", the run folders). Raises InputError when the folder holds neither."""
    path = Path(results)
    if not path.is_dir():
        raise InputError("RESULTS", str(path), "no such folder")
    if (path / RESULT_FILE).is_file():
        return "run", [path]
    runs = sorted(p.parent for p in path.glob(f"runs/*/{RESULT_FILE}"))
    if not runs:
        raise InputError("RESULTS", str(path), f"neither a run folder ({RESULT_FILE}) nor a sweep folder "
                         f"(runs/<run_id>/{RESULT_FILE})")
    return "sweep", runs


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
    elif prefix:
        out[prefix[:-1]] = d
    return out


def _scenario_flat(folder: Path, result: dict, overrides: dict) -> tuple[dict[str, Any], str]:
    """The run's settings as dotted keys, and where they came from."""
    if (folder / "scenario.yaml").is_file():
        raw = yaml.safe_load((folder / "scenario.yaml").read_text(encoding="utf-8")) or {}
        return {**_flatten(raw), **overrides}, "scenario.yaml"
    name = result.get("scenario")
    if isinstance(name, str) and name:
        from sitl.config.scenario import SCENARIO_DIR, load_scenario

        shipped = SCENARIO_DIR / f"{name}.yaml"
        if shipped.is_file():
            try:
                sc = load_scenario(shipped, overrides)
            except InputError:
                sc = None
            if sc is not None and sc.name == name:
                return {**_flatten(sc.model_dump(mode="json")), **overrides}, f"shipped scenario '{name}' + overrides"
    return dict(overrides), "overrides only"


def weather_class(flat: dict[str, Any]) -> str | None:
    """clear / fog / rain / snow / dusk / night from the scenario's weather (None if unknown)."""
    if not any(k.startswith("weather.") for k in flat):
        return None
    if flat.get("weather.night"):
        return "night"
    if (flat.get("weather.snow") or 0) > 0 or flat.get("weather.runway_surface") == "snow-edges":
        return "snow"
    if (flat.get("weather.rain") or 0) > 0:
        return "rain"
    visibility, sun = flat.get("weather.visibility_m"), flat.get("weather.sun_elevation_deg")
    if visibility is not None and visibility < 5000.0:
        return "fog"
    if sun is not None and sun < 10.0:
        return "dusk"
    return "clear"


def _first(flat: dict[str, Any], keys: Iterable[str]) -> Any:
    for k in keys:
        if flat.get(k) is not None:
            return flat[k]
    return None


def _settings(folder: Path, result: dict, overrides: dict) -> dict[str, Any]:
    flat, source = _scenario_flat(folder, result, overrides)
    if isinstance(result.get("vision"), dict):
        flat = {**_flatten(result["vision"], "vision."), **flat}
    refs = _first(flat, REFERENCE_KEYS)
    if isinstance(refs, list | tuple):
        refs = len(refs)
    edges = _first(flat, EDGE_KEYS)
    glide = (result.get("glideslope") or {}).get("glideslope_deg") or flat.get("approach.glideslope_deg")
    vision_on = flat.get("vision.enabled")
    if vision_on is False:  # the scenario's vision settings were not used
        edges, refs = None, None
    cam = result.get("camera") if isinstance(result.get("camera"), dict) else {}
    width, height = cam.get("width_px") or flat.get("camera.width_px"), cam.get("height_px") or flat.get(
        "camera.height_px")
    return {
        "source": source,
        "condition": weather_class(flat),
        "mount": flat.get("camera.mount"),
        "glideslope_deg": glide,
        "edge_detector": edges if isinstance(edges, str) else None,
        "n_references": int(refs) if isinstance(refs, int | float) and not isinstance(refs, bool) else None,
        "vision_enabled": vision_on,
        "width_px": int(width or DEFAULT_SIZE_PX[0]),
        "height_px": int(height or DEFAULT_SIZE_PX[1]),
        "size_known": bool(width and height),
    }


def _read_table(folder: Path, names: tuple[str, ...]) -> dict[str, list] | None:
    for name in names:
        p = folder / name
        if p.is_file():
            if p.suffix == ".parquet":
                import pyarrow.parquet as pq

                return pq.read_table(p).to_pydict()
            import pyarrow.csv as pacsv

            return pacsv.read_csv(p).to_pydict()
    return None


def load_run(folder: Path, tol: mx.Tolerance = DEFAULT_TOLERANCE) -> Run:
    """Read and score one run folder."""
    try:
        record = json.loads((folder / RESULT_FILE).read_text(encoding="utf-8"))
    except ValueError as exc:
        raise InputError(str(folder / RESULT_FILE), "", f"not valid JSON: {exc}") from None
    case = None
    if isinstance(record.get("sweep"), dict):  # a sweep's run: the run folder's result, with its place in the sweep
        sweep = record["sweep"]
        result, overrides, wall = record, sweep.get("overrides") or {}, sweep.get("wall_s")
        case = sweep.get("case") if isinstance(sweep.get("case"), dict) else None
    elif "result" in record and "overrides" in record:  # a sweep run written before the run-folder layout
        result, overrides, wall = record["result"] or {}, record["overrides"] or {}, record.get("wall_s")
        case = record.get("case") if isinstance(record.get("case"), dict) else None
    else:
        result, overrides, wall = record, {}, None
    settings = _settings(folder, result, overrides)
    settings["case"] = case.get("name") if case else None
    if case:  # a sweep's named case is the class its runs are reported under
        settings["condition"] = case.get("group") or case.get("name")
    run = Run(folder.name, folder, overrides, result, wall, settings, mx.flight_metrics(result))
    try:
        _score_vision(run, tol)
    except (ValueError, TypeError, OSError) as exc:  # a broken table is reported, not fatal to the report
        run.vision, run.latency_ms = None, {}
        run.notes.append(f"vision tables not scored: {type(exc).__name__}: {exc}")
    return run


def _score_vision(run: Run, tol: mx.Tolerance) -> None:
    folder, result = run.folder, run.result
    det, truth = _read_table(folder, DETECTION_FILES), _read_table(folder, TRUTH_FILES)
    if det is not None and truth is not None:
        traj = _read_table(folder, TRAJECTORY_FILES)
        heading = (result.get("runway") or {}).get("heading_deg")
        if traj is not None and heading is not None and "time_s" in truth and "heading_deg" in traj:
            truth["heading_error_deg"] = mx.true_heading_error_deg(truth["time_s"], traj, heading).tolist()
        s = run.settings
        if not s["size_known"]:
            run.notes.append(f"image size not recorded: scored as {s['width_px']}x{s['height_px']}")
        n_det, n_truth = len(next(iter(det.values()), [])), len(truth.get("frame", []))
        if "frame" not in det and n_det != n_truth:
            run.notes.append(f"detections carry no camera 'frame' column and number {n_det} against {n_truth} "
                             "camera frames: joined on the pipeline's frame_index, which may not be the camera's")
        run.vision = mx.vision_metrics(det, truth, s["width_px"], s["height_px"], tol)
        cols = mx.scored_detections(det, truth)  # timings of the camera frames, not of "no frame" steps
        for name in (c for c in cols if c.startswith("ms_")):
            v = cols[name][np.isfinite(cols[name])]
            if v.size:
                run.latency_ms[name[3:]] = v
    elif det is not None or truth is not None:
        run.notes.append("detections without ground truth" if det is not None else "ground truth without detections")


def load_results(results: str | Path, tol: mx.Tolerance = DEFAULT_TOLERANCE) -> tuple[str, list[Run]]:
    kind, folders = run_folders(results)
    return kind, [load_run(f, tol) for f in folders]


# Aggregation ----------------------------------------------------------------------------------


def pooled(runs: list[Run]) -> dict[str, float | None]:
    """Accuracy, F1 and detection rate over all sidelines and frames of these runs (counts summed,
    not percentages averaged)."""
    v = [r.vision for r in runs if r.vision]
    pred = sum(x["predictions"] for x in v)
    ok = sum(x["correct"] for x in v)
    gt = sum(x["truth_segments"] for x in v)
    seen = sum(x.get("frames_runway_visible") or 0 for x in v)
    found = sum((x.get("detection_rate") or 0.0) * (x.get("frames_runway_visible") or 0) for x in v)
    return {"accuracy_pct": 100.0 * ok / pred if pred else None, "f1": 2.0 * ok / (gt + pred) if gt + pred else None,
            "predictions": pred, "runs": len(v), "detection_rate": found / seen if seen else None}


def group(runs: list[Run], key: Callable[[Run], Any]) -> dict[Any, list[Run]]:
    out: dict[Any, list[Run]] = {}
    for r in runs:
        out.setdefault(key(r), []).append(r)
    return dict(sorted(out.items(), key=lambda kv: str(kv[0])))


def condition_labels(runs: list[Run]) -> dict[str, str]:
    """Run id -> condition: the sweep case (or else the weather class) plus every override that
    varies within it (except the seed)."""
    keys = sorted({k for r in runs for k in r.overrides})
    by_case = group(runs, lambda r: r.settings.get("case") or "")

    def varies(k: str) -> bool:
        return any(len({json.dumps(r.overrides.get(k), default=str) for r in rs}) > 1 for rs in by_case.values())

    varying = [k for k in keys if k != "seed" and varies(k)]
    out = {}
    for r in runs:
        case = r.settings.get("case")
        head = case if case and case == r.settings["condition"] else (
            f"{r.settings['condition']}/{case}" if case else r.settings["condition"] or "weather unknown")
        parts = [head] + [f"{k.split('.')[-1]}={r.overrides.get(k)}" for k in varying]
        out[r.run_id] = " · ".join(parts)
    return out


# Plots ----------------------------------------------------------------------------------------


def png_base64(fig: Figure) -> str:
    """A matplotlib figure as base64 PNG, for pages that embed their plots."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(fig: Figure, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{png_base64(fig)}">'


_BOX = re.compile(r"([-\d.]+)\.\.([-\d.]+) m along, \|cross\| <= ([\d.]+) m")


def touchdown_plot(runs: list[Run]) -> str | None:
    pts = [r for r in runs if r.flight["touchdown_along_m"] is not None]
    rwy = next((r.result.get("runway") for r in runs if r.result.get("runway")), None)
    if not pts or not rwy:
        return None
    fig = Figure(figsize=(10, 3.6))
    ax = fig.add_subplot()
    w, length, disp = rwy["width_m"], rwy["length_m"], rwy.get("displaced_threshold_m") or 0.0
    tdz = rwy.get("touchdown_zone_m")
    ax.add_patch(Rectangle((-disp, -w / 2), length, w, facecolor="0.85", edgecolor="k", label="runway (paved)"))
    ax.axvline(0.0, color="k", lw=2, label="landing threshold")
    if tdz:
        ax.add_patch(Rectangle((0, -w / 2), tdz, w, facecolor="tab:blue", alpha=0.15,
                               label=f"touchdown zone {tdz:.0f} m"))
    ax.axhline(0.0, color="w", lw=1, ls="--")
    box = next((m for r in runs for c in r.result.get("criteria", []) if c.get("name") == "touchdown_box"
                for m in [_BOX.search(str(c.get("expected", "")))] if m), None)
    if box:
        lo, hi, cm = (float(g) for g in box.groups())
        ax.add_patch(Rectangle((lo, -cm), hi - lo, 2 * cm, fill=False, ls="--", ec="tab:green", label="expected box"))
    for passed, colour, label in ((True, "tab:green", "passed"), (False, "tab:red", "failed")):
        sel = [r for r in pts if r.flight["passed"] is passed]
        if sel:
            ax.scatter([r.flight["touchdown_along_m"] for r in sel], [r.flight["touchdown_cross_m"] for r in sel],
                       c=colour, s=30, zorder=5, label=f"touchdown ({label})", edgecolors="k", linewidths=0.5)
    far = max(tdz or 0.0, *(r.flight["touchdown_along_m"] for r in pts)) + 150.0
    ax.set_xlim(-disp - 50.0, min(length - disp + 50.0, far))
    ax.set_ylim(w / 2 + 8, -w / 2 - 8)  # inverted: right of the centreline is down, as seen from above
    ax.set_xlabel("along track from the landing threshold (m)")
    ax.set_ylabel("cross track (m, + right)")
    ax.set_title(f"Touchdown dispersion, {rwy.get('airport', '')} {rwy.get('designator', '')} "
                 f"({length:.0f} m x {w:.0f} m; axes not to scale)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=8, ncols=5, frameon=False)
    return _img(fig, "touchdown dispersion on the runway")


def decisions_plot(runs: list[Run], labels: dict[str, str]) -> tuple[str, list[list[Any]]]:
    by = group(runs, lambda r: labels[r.run_id])
    kinds = sorted({r.flight["decision"] or "none" for r in runs})
    fig = Figure(figsize=(8, 0.5 * len(by) + 1.5))
    ax = fig.add_subplot()
    left = np.zeros(len(by))
    names = list(by)
    for kind in kinds:
        counts = np.array([sum(1 for r in by[n] if (r.flight["decision"] or "none") == kind) for n in names])
        ax.barh(names, counts, left=left, label=kind)
        left += counts
    ax.set_xlabel("runs")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_title("Decision per condition")
    ax.legend(fontsize=8)
    rows = [[n, len(rs), *(sum(1 for r in rs if (r.flight["decision"] or "none") == k) for k in kinds),
             sum(1 for r in rs if r.flight["passed"])] for n, rs in by.items()]
    return _img(fig, "decision outcomes per condition"), [["condition", "runs", *kinds, "expectation held"], *rows]


def accuracy_by_class_plot(runs: list[Run]) -> tuple[str, list[list[Any]]]:
    scored = [r for r in runs if r.vision]
    classes = list(group(scored, lambda r: r.settings["condition"] or "unknown"))
    detectors = list(group(scored, lambda r: r.settings["edge_detector"] or "unknown"))
    fig = Figure(figsize=(9, 3.5))
    axes = fig.subplots(1, 2)
    rows = []
    width = 0.8 / max(1, len(detectors))
    for j, d in enumerate(detectors):
        acc, f1 = [], []
        for c in classes:
            p = pooled([r for r in scored if (r.settings["condition"] or "unknown") == c
                        and (r.settings["edge_detector"] or "unknown") == d])
            acc.append(p["accuracy_pct"] if p["accuracy_pct"] is not None else np.nan)
            f1.append(p["f1"] if p["f1"] is not None else np.nan)
            if p["runs"]:
                rows.append([c, d, p["runs"], p["predictions"], fmt_value(p["accuracy_pct"]), fmt_value(p["f1"], 3)])
        x = np.arange(len(classes)) + j * width
        axes[0].bar(x, acc, width, label=d)
        axes[1].bar(x, f1, width, label=d)
    for ax, name in ((axes[0], "accuracy (%)"), (axes[1], "F1")):
        ax.set_xticks(np.arange(len(classes)) + width * (len(detectors) - 1) / 2, classes)
        ax.set_ylabel(name)
        ax.set_ylim(0, 100 if "%" in name else 1)
        ax.legend(title="edge detector", fontsize=8)
    fig.suptitle("Sideline accuracy and F1 per scenario class and edge detector")
    return _img(fig, "accuracy and F1 per class"), [["class", "edge detector", "runs", "predicted sidelines",
                                                      "accuracy %", "F1"], *rows]


def accuracy_glideslope_plot(runs: list[Run]) -> tuple[str, list[list[Any]]] | None:
    scored = [r for r in runs if r.vision and r.settings["glideslope_deg"] is not None and r.settings["mount"]]
    if not scored:
        return None
    fig = Figure(figsize=(6, 3.5))
    ax = fig.add_subplot()
    rows = []
    for mount, rs in group(scored, lambda r: r.settings["mount"]).items():
        by = group(rs, lambda r: float(r.settings["glideslope_deg"]))
        xs = sorted(by)
        ps = [pooled(by[x]) for x in xs]
        line = ax.plot(xs, [np.nan if p["accuracy_pct"] is None else p["accuracy_pct"] for p in ps], "o-",
                       label=f"{mount} camera: accuracy")[0]
        ax.plot(xs, [np.nan if p["detection_rate"] is None else 100 * p["detection_rate"] for p in ps], "s--",
                c=line.get_color(), label=f"{mount} camera: frames with a detection")
        rows += [[mount, x, len(by[x]), fmt_value(p["accuracy_pct"]), fmt_value(p["f1"], 3),
                  fmt_value(p["detection_rate"], 3)]
                 for x, p in zip(xs, ps, strict=True)]
    ax.set_xlabel("glideslope (deg)")
    ax.set_ylabel("%")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    ax.set_title("Accuracy and detection rate against glideslope")
    return _img(fig, "accuracy against glideslope"), [["mount", "glideslope deg", "runs", "accuracy %", "F1",
                                                       "detection rate"], *rows]


def references_plot(runs: list[Run]) -> tuple[str, list[list[Any]]] | None:
    scored = [r for r in runs if r.vision and r.settings["n_references"] is not None]
    if not scored:
        return None
    by = group(scored, lambda r: int(r.settings["n_references"]))
    xs = sorted(by)
    acc = [pooled(by[x])["accuracy_pct"] for x in xs]
    ms, det_ms = [], []
    for x in xs:
        v = np.concatenate([r.latency_ms.get("total", np.zeros(0)) for r in by[x]])
        ms.append(float(np.median(v)) if v.size else None)
        d = np.concatenate([r.latency_ms.get("detect", np.zeros(0)) for r in by[x]])
        det_ms.append(float(np.median(d)) if d.size else None)
    fig = Figure(figsize=(6, 3.5))
    ax = fig.add_subplot()
    ax.plot(xs, [np.nan if v is None else v for v in ms], "o-", c="tab:orange", label="median total ms")
    ax.plot(xs, [np.nan if v is None else v for v in det_ms], "^-", c="tab:red", label="median re-detection ms")
    ax.set_xlabel("reference images")
    ax.set_ylabel("processing time per frame (ms, median)")
    ax.set_ylim(bottom=0)
    ax2 = ax.twinx()
    ax2.plot(xs, [np.nan if v is None else v for v in acc], "s--", c="tab:blue", label="accuracy %")
    ax2.set_ylabel("sideline accuracy (%)")
    ax2.set_ylim(0, 100)
    fig.legend(loc="lower right", fontsize=8)
    ax.set_title("Processing time and accuracy against the number of reference images")
    f1 = [pooled(by[x])["f1"] for x in xs]
    rows = [[x, len(by[x]), fmt_value(t), fmt_value(d), fmt_value(a), fmt_value(f, 3)]
            for x, t, d, a, f in zip(xs, ms, det_ms, acc, f1, strict=True)]
    return _img(fig, "time and accuracy against references"), [["references", "runs", "median total ms",
                                                                "median re-detection ms", "accuracy %", "F1"], *rows]


def timing_plot(runs: list[Run]) -> tuple[str, list[list[Any]]] | None:
    stages = sorted({s for r in runs for s in r.latency_ms})
    if not stages:
        return None
    data = {s: np.concatenate([r.latency_ms[s] for r in runs if s in r.latency_ms]) for s in stages}
    fig = Figure(figsize=(8, 3.5))
    ax = fig.add_subplot()
    ax.boxplot([data[s] for s in stages], tick_labels=stages, showfliers=False)
    ax.set_ylabel("ms per frame that ran the stage")
    ax.set_title("Per-stage processing time (all runs)")
    rows = [[s, data[s].size, fmt_value(float(np.median(data[s])), 2), fmt_value(float(np.percentile(data[s], 95)), 2)]
            for s in stages]
    return _img(fig, "per-stage timing"), [["stage", "frames", "median ms", "p95 ms"], *rows]


# HTML -----------------------------------------------------------------------------------------


def fmt_value(v: Any, digits: int = 1) -> str:
    """A value as a table shows it: '–' for missing or non-finite, yes/no, fixed digits."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def _table(rows: list[list[Any]], css: str = "") -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt_value(c) if not isinstance(c, str) else c)}</td>"
                                    for c in row)
                   + "</tr>" for row in rows[1:])
    return f'<table class="{css}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def runs_table(runs: list[Run], labels: dict[str, str]) -> list[list[Any]]:
    rows: list[list[Any]] = [["run", "condition", "mount", "glideslope deg", "edges", "refs", "outcome", "decision",
                              "vision decision", "expectation held", "failed criteria", "touchdown along m",
                              "touchdown cross m", "sink m/s", "accuracy %", "F1", "detection rate",
                              "false detections", "wall s"]]
    for r in runs:
        f, s, v = r.flight, r.settings, r.vision or {}
        rows.append([r.run_id, labels[r.run_id], s["mount"] or "–", s["glideslope_deg"], s["edge_detector"] or "–",
                     s["n_references"], f["outcome"] or "–", f["decision"] or "–",
                     f["vision_decision"] or "–", f["passed"],
                     ", ".join(f["failed_criteria"]) or (f["error"] or "–"), f["touchdown_along_m"],
                     fmt_value(f["touchdown_cross_m"], 2), fmt_value(f["sink_rate_m_s"], 2), v.get("accuracy_pct"),
                     fmt_value(v.get("f1"), 3), fmt_value(v.get("detection_rate"), 3), v.get("false_detections"),
                     r.wall_s])
    return rows


def vision_table(runs: list[Run]) -> list[list[Any]]:
    rows: list[list[Any]] = [["run", "frames", "runway in view", "predicted sidelines", "correct",
                              "angle err deg (median L/R)",
                              "endpoint dist px (median L/R)", "first detection s", "time to detect s",
                              "cross-track err m rms", "heading err deg rms", "unscored rows"]]
    for r in runs:
        v = r.vision
        if not v:
            continue
        sd = v["sides"]
        rows.append([r.run_id, v["frames"], v["frames_runway_visible"], v["predictions"], v["correct"],
                     f"{fmt_value(sd['left']['angle_err_deg']['median'], 2)} / "
                     f"{fmt_value(sd['right']['angle_err_deg']['median'], 2)}",
                     f"{fmt_value(sd['left']['endpoint_dist_px']['median'])} / "
                     f"{fmt_value(sd['right']['endpoint_dist_px']['median'])}",
                     fmt_value(v["first_detection_time_s"], 2), fmt_value(v["time_to_first_detection_s"], 2),
                     fmt_value(v["cross_track_err_m"]["rms"], 2), fmt_value(v["heading_err_deg"]["rms"], 2),
                     v["unscored_detections"]])
    return rows


CSS = """body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em;font-size:12px}th,td{border:1px solid #bbb;padding:2px 6px}
th{background:#eee}td{text-align:right}td:first-child{text-align:left}.nodata{color:#a40;font-style:italic}
img{max-width:100%}"""


def distance_table(runs: list[Run]) -> list[list[Any]] | None:
    """Per class and edge detector, per along-track band (``metrics.by_distance``, pooled): correct /
    predicted / true sidelines, so where an approach loses its sidelines can be read. None: no run
    has the truth's along-track distance."""
    scored = [r for r in runs if r.vision and r.vision.get("by_distance")]
    if not scored:
        return None
    labels = mx.band_labels()
    pooled_bands: dict[tuple[str, str], list[list[int]]] = {}
    for r in scored:
        key = (r.settings["condition"] or "unknown", r.settings["edge_detector"] or "unknown")
        acc = pooled_bands.setdefault(key, [[0, 0, 0] for _ in labels])
        for k, b in enumerate(r.vision["by_distance"]):
            acc[k][0] += b["correct"]
            acc[k][1] += b["predictions"]
            acc[k][2] += b["truths"]
    used = [k for k in range(len(labels)) if any(v[k][2] or v[k][1] for v in pooled_bands.values())]
    if not used:
        return None
    rows: list[list[Any]] = [["class", "edge detector", *(labels[k] for k in used)]]
    for (c, d), bands in pooled_bands.items():
        rows.append([c, d, *(f"{bands[k][0]} / {bands[k][1]} / {bands[k][2]}" for k in used)])
    return rows


DISTANCE_WHY = ("each cell: correct / predicted / true sidelines of the frames in that band of along-track "
                "distance before the threshold (past the threshold: the landing roll or a go-around's overflight)")


def render_html(runs: list[Run], kind: str, source: str, tol: mx.Tolerance) -> str:
    labels = condition_labels(runs)
    scored = [r for r in runs if r.vision]
    sections: list[tuple[str, str]] = []
    missing: list[tuple[str, str]] = []

    def section(title: str, body: str | None, why: str = "") -> None:
        if body is None:
            missing.append((title, why))
            body = f'<p class="nodata">{NO_DATA}: {html.escape(why)}</p>'
        sections.append((title, body))

    section("Runs", _table(runs_table(runs, labels), "runs"))
    td = touchdown_plot(runs)
    section("Touchdown dispersion", td, "no run touched down")
    img, rows = decisions_plot(runs, labels)
    section("Decision outcomes per condition", img + _table(rows))
    no_vision = "no run folder has both detections and ground truth (detections.parquet + truth.parquet)"
    if scored:
        img, rows = accuracy_by_class_plot(runs)
        section("Sideline accuracy and F1 per scenario class and edge detector", img + _table(rows))
        section("Vision metrics per run", _table(vision_table(runs)))
        dt = distance_table(runs)
        section("Sidelines by distance before the threshold",
                None if dt is None else f"<p>{html.escape(DISTANCE_WHY)}.</p>" + _table(dt),
                "the ground truth has no along_track_distance_m for the scored frames")
    else:
        section("Sideline accuracy and F1 per scenario class and edge detector", None, no_vision)
        section("Vision metrics per run", None, no_vision)
    g = accuracy_glideslope_plot(runs)
    section("Accuracy against glideslope, nose and belly cameras", None if g is None else g[0] + _table(g[1]),
            no_vision if not scored else "the camera mount or the glideslope of the scored runs is not recorded")
    refs = references_plot(runs)
    section("Processing time and accuracy against the number of reference images",
            None if refs is None else refs[0] + _table(refs[1]),
            no_vision if not scored
            else f"no scored run records its number of references ({', '.join(REFERENCE_KEYS)})")
    tp = timing_plot(runs)
    section("Per-stage timing", None if tp is None else tp[0] + _table(tp[1]), "no ms_<stage> columns in detections")

    n_pass = sum(1 for r in runs if r.flight["passed"])
    srcs = sorted({r.settings["source"] for r in runs})
    notes = sorted({f"{r.run_id}: {n}" for r in runs for n in r.notes})
    any_run = next(iter(scored), None)
    tau = tol.describe(any_run.settings["width_px"], any_run.settings["height_px"]) if any_run else None
    rule = (f"a predicted sideline is correct when it is on the ground truth's side of the runway axis, both "
            f"ground-truth endpoints (clipped to the image) are within τ of the predicted line and the angle "
            f"between them is within {tol.angle_deg:g}°; τ = "
            + (f"{tol.px:g} px" if tol.px is not None else f"{tol.diag_frac:g} × image diagonal")
            + (f" ({tau['tau_px']:.1f} px at {any_run.settings['width_px']}x{any_run.settings['height_px']})"
               if tau else "")
            + ". Accuracy = correct / predicted × 100 (the paper's Eq. 12); F1 = 2Nc/(Ng+Nt), left matched to left "
              "and right to right; class results pool the counts of their runs.")
    head = [f"<h1>runway-sitl report</h1><p>{html.escape(kind)} <code>{html.escape(source)}</code>: {len(runs)} runs, "
            f"{n_pass} met their expectations, {len(scored)} with vision scores.</p>",
            f"<p>Settings from: {html.escape(', '.join(srcs))}.</p><p>Scoring rule: {html.escape(rule)}</p>"]
    if missing:
        head.append("<p>Sections with " + NO_DATA + ":</p><ul>" + "".join(
            f"<li>{html.escape(t)}: {html.escape(w)}</li>" for t, w in missing) + "</ul>")
    if notes:
        head.append("<p>Notes:</p><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
    toc = "<ul>" + "".join(f'<li><a href="#s{i}">{html.escape(t)}</a></li>'
                           for i, (t, _) in enumerate(sections)) + "</ul>"
    body = "".join(f'<h2 id="s{i}">{html.escape(t)}</h2>{b}' for i, (t, b) in enumerate(sections))
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>runway-sitl report</title>'
            f"<style>{CSS}</style></head><body>{''.join(head)}{toc}{body}</body></html>\n")


def _md_table(rows: list[list[Any]]) -> str:
    cell = lambda c: (fmt_value(c) if not isinstance(c, str) else c).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(cell(c) for c in rows[0]) + " |", "|" + "---|" * len(rows[0])]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows[1:]]
    return "\n".join(lines) + "\n"


def render_markdown(runs: list[Run], source: str, tol: mx.Tolerance) -> str:
    """The report's tables as Markdown (for a README or docs/results): the same numbers as the page."""
    labels = condition_labels(runs)
    scored = [r for r in runs if r.vision]
    out = [f"# runway-sitl results: {source}\n", f"{len(runs)} runs, {sum(1 for r in runs if r.flight['passed'])} met "
           f"their expectations, {len(scored)} with vision scores; "
           f"{sum(r.vision['frames'] for r in scored)} camera frames scored.\n"]
    if scored:
        s = scored[0].settings
        t = tol.describe(s["width_px"], s["height_px"])
        out.append(f"Scoring: a predicted sideline is correct when it is on the true sideline's side, both true "
                   f"endpoints "
                   f"lie within {t['tau_px']:.1f} px ({tol.diag_frac:g} of the {s['width_px']}x{s['height_px']} "
                   f"diagonal) of it and the angle is within {tol.angle_deg:g} deg.\n")
        rows = accuracy_by_class_plot(runs)[1]
        frames = {(c, d): sum(r.vision["frames"] for r in scored if (r.settings["condition"] or "unknown") == c
                              and (r.settings["edge_detector"] or "unknown") == d) for c, d, *_ in rows[1:]}
        rows = [rows[0][:3] + ["frames"] + rows[0][3:]] + [row[:3] + [frames[(row[0], row[1])]] + row[3:]
                                                          for row in rows[1:]]
        if len({row[0] for row in rows[1:]}) > 1:  # every class pooled, per detector
            for d, rs in group(scored, lambda r: r.settings["edge_detector"] or "unknown").items():
                p = pooled(rs)
                rows.append(["all", d, p["runs"], sum(r.vision["frames"] for r in rs), p["predictions"],
                             fmt_value(p["accuracy_pct"]), fmt_value(p["f1"], 3)])
        out += ["## Sideline accuracy and F1 per class and edge detector\n", _md_table(rows)]
        dt = distance_table(runs)
        if dt is not None:
            why = DISTANCE_WHY[0].upper() + DISTANCE_WHY[1:]
            out += ["## Sidelines by distance before the threshold\n", why + ".\n", _md_table(dt)]
    for title, made in (("Accuracy against glideslope", accuracy_glideslope_plot(runs)),
                        ("Processing time and accuracy against reference images", references_plot(runs)),
                        ("Per-stage timing", timing_plot(runs))):
        if made is not None:
            out += [f"## {title}\n", _md_table(made[1])]
    out += ["## Decisions per condition\n", _md_table(decisions_plot(runs, labels)[1])]
    return "\n".join(out)



def metrics_json(runs: list[Run]) -> dict[str, Any]:
    return {"runs": [{"run_id": r.run_id, "overrides": r.overrides, "settings": r.settings, "flight": r.flight,
                      "vision": r.vision, "notes": r.notes} for r in runs]}


def build_report(results: str | Path, out_dir: str | Path, tol: mx.Tolerance = DEFAULT_TOLERANCE) -> Path:
    """Score the results and write ``out_dir/report.html`` (and ``metrics.json``); returns the page."""
    kind, runs = load_results(results, tol)
    out = Path(out_dir)
    page = render_html(runs, kind, str(results), tol)
    from sitl.output.tables import dumps_json  # the rig's JSON: no NaN

    atomic_write(out / "metrics.json", dumps_json(_json_safe(metrics_json(runs))))
    atomic_write(out / "tables.md", render_markdown(runs, str(results), tol))
    atomic_write(out / "report.html", page)
    return out / "report.html"


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    return obj
