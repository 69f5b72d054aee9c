"""The one error type users see for bad input: file, field, and what was expected."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input. Printed as one line, ``FILE: FIELD: MESSAGE``; the CLI exits with 2."""

    exit_code = 2

    def __init__(self, source: str, field: str, message: str) -> None:
        self.source = str(source)
        self.field = field
        self.message = message
        super().__init__(self.one_line())

    def one_line(self) -> str:
        parts = [p for p in (self.source, self.field) if p]
        return ": ".join([*parts, self.message])
