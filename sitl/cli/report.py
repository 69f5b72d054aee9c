"""``report``: a sweep's (or a run's) results as one HTML page."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from sitl.errors import EXIT_OK, InputError

if TYPE_CHECKING:
    from sitl.evaluation.metrics import Tolerance



def _tolerance(args: argparse.Namespace) -> Tolerance:
    from sitl.evaluation.metrics import Tolerance

    for name, value in (("--tol-px", args.tol_px), ("--tol-frac", args.tol_frac), ("--tol-angle-deg", args.tol_angle)):
        if value is not None and not math.isfinite(value):
            raise InputError(name, str(value), "must be a finite number")
    try:
        return Tolerance(px=args.tol_px, diag_frac=args.tol_frac, angle_deg=args.tol_angle)
    except ValueError as exc:
        raise InputError("--tol-*", "", str(exc)) from None


def cmd_report(args: argparse.Namespace) -> int:
    from sitl.evaluation.report import build_report, run_folders

    kind, folders = run_folders(args.results)  # raises InputError before anything is written
    tol = _tolerance(args)
    out_dir = Path(args.out) if args.out else Path(args.results) / "report"
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("--out", str(out_dir), "is a file, not a folder")
    page = build_report(args.results, out_dir, tol)
    if not args.quiet:
        print(f"report of {len(folders)} run{'s' if len(folders) != 1 else ''} ({kind}): {page}")
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser(
        "report", help="an HTML report of a sweep's or a run's results",
        description="Score every run of a sweep output folder (or one run folder) against its ground truth and "
        "write DIR/report.html (self-contained: plots embedded) and DIR/metrics.json. Sections whose data the "
        "results lack say so. A predicted sideline counts as correct when it is on the right side, both "
        "ground-truth endpoints are within the pixel tolerance of it, and the angle is within --tol-angle-deg.",
    )
    r.add_argument("results", metavar="RESULTS", help="sweep output folder (runs/<id>/result.json) or a run folder")
    r.add_argument("--out", metavar="DIR", help="output folder (default RESULTS/report)")
    r.add_argument("--tol-px", type=float, default=None, dest="tol_px", metavar="PX",
                   help="endpoint tolerance in pixels (default: --tol-frac of the image diagonal)")
    r.add_argument("--tol-frac", type=float, default=0.01, dest="tol_frac", metavar="F",
                   help="endpoint tolerance as a fraction of the image diagonal (default 0.01)")
    r.add_argument("--tol-angle-deg", type=float, default=3.0, dest="tol_angle", metavar="DEG",
                   help="angle tolerance between predicted and true sideline (default 3)")
    r.add_argument("--quiet", action="store_true", help="print nothing on success")
    r.set_defaults(func=cmd_report)

