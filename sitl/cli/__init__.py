"""``runway-sitl``: argument parsing only. Every command is a thin layer over the hall's Python
API; nothing outside this package imports it (a test enforces that).

Each command group is a module with ``register(subparsers)``; its handler imports what the
command needs when it runs, so ``runway-sitl --help`` and a flight-only run start quickly.
"""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    from sitl.cli.main import main as _main

    return _main(argv)
