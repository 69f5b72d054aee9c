"""What every entry point shares: the parser's common options and the error handling (bad input
is one line on stderr and exit code 2). ``sitl.cli`` uses it for the whole CLI; each ``cli_*``
module's ``main`` uses it to run its own subcommands alone."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from sitl import data
from sitl.errors import InputError

EXIT_OK, EXIT_CRITERIA_FAILED, EXIT_INPUT = 0, 1, 2

Register = Callable[[argparse._SubParsersAction], None]


def new_parser(description: str | None = None) -> tuple[argparse.ArgumentParser, argparse._SubParsersAction]:
    parser = argparse.ArgumentParser(prog="runway-sitl", description=description)
    parser.add_argument("--data", metavar="DIR",
                        help=f"runway data folder (default ${data.DATA_ENV} or ../shared/data)")
    return parser, parser.add_subparsers(dest="command", metavar="COMMAND")


def dispatch(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    try:
        if args.data:
            data.set_data_dir(args.data)
        return int(args.func(args))
    except InputError as exc:
        print(f"runway-sitl: error: {exc.one_line()}", file=sys.stderr)
        return EXIT_INPUT


def run_main(register: Register, argv: list[str] | None = None) -> int:
    """Run the subcommands ``register`` adds, on their own."""
    parser, sub = new_parser()
    register(sub)
    return dispatch(parser, argv)
