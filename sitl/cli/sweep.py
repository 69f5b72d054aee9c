"""``sweep``: a batch of runs over a base scenario's axes."""

from __future__ import annotations

import argparse
from pathlib import Path

from sitl.cli.common import add_gl_device, add_quiet
from sitl.errors import EXIT_CRITERIA_FAILED, EXIT_INPUT, EXIT_INTERNAL, EXIT_OK, InputError


def cmd_sweep(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from sitl.config.names import default_sweep_dir
    from sitl.config.sweepfile import load_sweep
    from sitl.evaluation.sweep import run_sweep

    if args.workers < 1 or args.workers > 256:
        raise InputError("--workers", str(args.workers), "must be 1..256")
    if args.executor == "dask" and not args.scheduler:
        raise InputError("--scheduler", "", "the dask executor needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    sweep = load_sweep(args.sweep)  # every run validated before the first starts
    out_dir = Path(args.out) if args.out else default_sweep_dir(sweep.name)
    columns = [TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TextColumn("failed {task.fields[failed]} running {task.fields[running]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*columns, disable=args.quiet, transient=False) as bar:
        task = bar.add_task(sweep.name, total=len(sweep.runs), failed=0, running=0)

        def on_progress(p) -> None:  # noqa: ANN001 - a sitl.evaluation.sweep.Progress
            bar.update(task, completed=p.done + p.skipped, failed=p.failed, running=p.running)

        summary = run_sweep(sweep, out_dir, workers=args.workers, executor=args.executor,
                            scheduler=args.scheduler, on_progress=on_progress, retry_errors=args.retry_errors)
        bar.update(task, completed=len(sweep.runs))
    if not args.quiet:
        print(f"{sweep.name}: {summary['runs']} runs ({summary['ran']} run now, {summary['skipped']} already done), "
              f"{summary['passed']} passed, {summary['failed_criteria']} failed criteria, {summary['errors']} errors "
              f"({summary['internal_errors']} internal); {summary['wall_s']:.1f} s; results in {out_dir}/ "
              "(results.parquet, results.csv, summary.json, junit.xml)")
    if summary["internal_errors"]:
        return EXIT_INTERNAL  # the rig failed: tools such as `make paper` must stop, not read it as a failed run
    if summary["errors"]:
        return EXIT_INPUT
    return EXIT_OK if summary["failed_criteria"] == 0 else EXIT_CRITERIA_FAILED


def register(sub: argparse._SubParsersAction) -> None:
    sw = sub.add_parser("sweep", help="run a batch: a base scenario over axes (grid or random)",
                        description="Run every combination of a sweep file's axes; each run writes the same run "
                        "folder as 'run'. Finished runs are skipped on a rerun (when the resolved scenario and the "
                        "files it names are unchanged), failed runs are recorded and the "
                        "sweep goes on. Exit 0 when every run passed its criteria, 1 when one failed them, 2 when "
                        "a run had bad input, 3 when the rig failed in a run (an internal error).")
    sw.add_argument("sweep", help="sweep YAML file, or the name of a shipped one (see 'sweeps' in the README)")
    sw.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    sw.add_argument("--executor", choices=["local", "dask"], default="local")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address, with --executor dask")
    sw.add_argument("--out", metavar="DIR", help="output folder (default runs/sweeps/<name>)")
    sw.add_argument("--retry-errors", action="store_true", dest="retry_errors",
                    help="on a rerun, run again the runs that ended in an error (default: keep their record)")
    add_quiet(sw)
    add_gl_device(sw)
    sw.set_defaults(func=cmd_sweep)
