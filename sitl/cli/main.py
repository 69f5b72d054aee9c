"""The ``runway-sitl`` parser: every command group registers its subcommands here."""

from __future__ import annotations

from sitl.cli import edges, onboard, references, report, run, scenes, sweep, vision
from sitl.cli.common import dispatch, new_parser

GROUPS = (run, sweep, scenes, references, vision, onboard, edges, report)


def build_parser():  # -> argparse.ArgumentParser
    parser, sub = new_parser("Software-in-the-loop rig for vision-led autonomous landing of fixed-wing UAVs. "
                             "Exit codes: 0 every criterion held, 1 a criterion failed, 2 bad input, "
                             "3 an internal error.")
    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    return dispatch(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
