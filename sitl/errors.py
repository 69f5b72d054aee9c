"""The errors users see, and the exit codes they map to.

Exit codes of every command: 0 every criterion held; 1 a criterion failed (the run is fine, its
result is not); 2 bad input (one line naming the file, the field and what was expected; nothing
written); 3 an internal error (one line on stderr, the traceback in the run folder's ``run.log``).
"""

from __future__ import annotations

EXIT_OK, EXIT_CRITERIA_FAILED, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
MAX_LINE = 400  # an error line never echoes a huge value whole


def elide(text: str, limit: int = MAX_LINE) -> str:
    """``text`` cut to ``limit`` characters, the middle elided (one line: newlines shown as spaces)."""
    text = " ".join(str(text).split("\n"))
    if len(text) <= limit:
        return text
    keep = (limit - 5) // 2
    return f"{text[:keep]} ... {text[-keep:]}"


class InputError(Exception):
    """Bad user input. Printed as one line, ``FILE: FIELD: MESSAGE``; the CLI exits with 2."""

    exit_code = EXIT_INPUT

    def __init__(self, source: str, field: str, message: str) -> None:
        self.source = str(source)
        self.field = str(field)
        self.message = str(message)
        super().__init__(self.one_line())

    def one_line(self) -> str:
        parts = [elide(p, 160) for p in (self.source, self.field) if p]
        return elide(": ".join([*parts, elide(self.message, 240)]))


class InjectedFault(RuntimeError):
    """An internal error raised on purpose (``$RUNWAY_SITL_FAULT``), to test that tools stop on exit 3."""
