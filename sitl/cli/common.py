"""What every command shares: the top-level parser, common options, building an options
dataclass from parsed arguments, and the error handling that maps to the exit codes.

Exit codes (:mod:`sitl.errors`): 0 every criterion held; 1 a criterion failed; 2 bad input (one
line on stderr, nothing written); 3 an internal error (one line on stderr; the traceback in the
run folder's ``run.log``, or in the log file the line names).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
import traceback
from typing import Any, TypeVar

from sitl.errors import EXIT_INPUT, EXIT_INTERNAL, InputError, elide

T = TypeVar("T")
DATA_ENV = "RUNWAY_SITL_DATA"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit 2, as every bad input
        where = self.prog.removeprefix("runway-sitl").strip()
        self.exit(EXIT_INPUT, f"runway-sitl: error: {where + ': ' if where else ''}{elide(message)}\n")


def new_parser(description: str | None = None) -> tuple[argparse.ArgumentParser, argparse._SubParsersAction]:
    parser = _Parser(prog="runway-sitl", description=description)
    parser.add_argument("--data", metavar="DIR", help=f"runway data folder holding ourairports-runways.csv "
                        f"(default ${DATA_ENV}, else the copy shipped with the package)")
    return parser, parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)


def add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field, e.g. --set approach.glideslope_deg=8 (repeatable)")


GL_DEVICE_ENV = "RUNWAY_SITL_GL_DEVICE"  # as sitl.bridges.renderer (not imported here: start-up time)


def add_gl_device(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gl-device", dest="gl_device", metavar="DEV",
                   help=f"EGL device to render on: auto (a GPU if present, else llvmpipe), llvmpipe, or an index "
                   f"(default ${GL_DEVICE_ENV}, else auto)")


def _apply_gl_device(args: argparse.Namespace) -> None:
    """``--gl-device`` goes into the environment, so sweep workers and the onboard process get it too."""
    value = getattr(args, "gl_device", None)
    if value is None:
        return
    text = str(value).strip().lower()
    if not (text in ("auto", "llvmpipe") or text.isdigit()):
        raise InputError("--gl-device", str(value), "expected auto, llvmpipe or a device index (0, 1, ...)")
    os.environ[GL_DEVICE_ENV] = text


def add_sf_flags(p: argparse.ArgumentParser) -> None:
    """The Structured Forests flags of ``vision`` and ``onboard`` (the defaults are EdgeConfig's; not
    imported from it here: start-up time)."""
    p.add_argument("--sf-trees", type=int, default=2, dest="sf_trees", metavar="N",
                   help="Structured Forests trees evaluated per location (default 2)")
    p.add_argument("--sf-blur", type=float, default=0.0, dest="sf_blur", metavar="SIGMA",
                   help="a fixed Gaussian blur before Structured Forests, for noisy cameras (e.g. 1.0-1.6; "
                   "default 0: none, the noise-adaptive blur applies)")
    p.add_argument("--sf-noise-gate", type=float, default=2.0, dest="sf_noise_gate", metavar="GREY",
                   help="Structured Forests: blur a crop whose estimated sensor noise exceeds this many grey levels "
                   "until ~0.8 remains (used when --sf-blur is 0; default 2; 0: off)")
    p.add_argument("--sf-snap", type=int, default=3, dest="sf_snap", metavar="PX",
                   help="Structured Forests: in crops stretched for low contrast or blurred for noise, move the "
                   "forest's edges onto Canny's where one lies within PX crop px (default 3; 0: the forest's own "
                   "edges)")
    p.add_argument("--sf-model", metavar="FILE", dest="sf_model",
                   help="Structured Forests model (default: the shipped one)")


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def options_from(args: argparse.Namespace, cls: type[T], **extra: Any) -> T:
    """The options dataclass ``cls`` filled from the parsed arguments of the same names."""
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    values = {n: getattr(args, n) for n in names if hasattr(args, n)}
    values.update(extra)
    return cls(**values)


def _log_internal(exc: BaseException, command: str | None) -> str:
    """Write the traceback to a log file in the cache folder; its path."""
    from sitl.config import paths

    text = "".join(traceback.format_exception(exc))
    try:
        folder = paths.cache_dir("logs")
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{command or 'runway-sitl'}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        path.write_text(text, encoding="utf-8")
        return str(path)
    except OSError:
        print(text, file=sys.stderr)
        return "(printed above)"


def dispatch(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2): returned, so callers in-process get it too
        return int(exc.code or 0) if isinstance(exc.code, int | None) else EXIT_INPUT
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    try:
        if args.data:
            from sitl.world import runway_data

            runway_data.set_data_dir(args.data)
            runway_data.data_dir()  # a folder without the table is bad input now, not mid-run
        _apply_gl_device(args)
        return int(args.func(args))
    except InputError as exc:
        print(f"runway-sitl: error: {exc.one_line()}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("runway-sitl: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - an internal error: one line here, the traceback in a log
        log = getattr(exc, "log", None)
        where = str(log) if log is not None else _log_internal(exc, args.command)
        print(f"runway-sitl: internal error: {elide(str(exc) or type(exc).__name__, 300)} (traceback in {where})",
              file=sys.stderr)
        return EXIT_INTERNAL
