"""Reading YAML from users: scenario and sweep files, ``--set`` values.

Safe loading only, with bounds: files over ``MAX_FILE_BYTES``, text that is not UTF-8, more than
``MAX_ALIASES`` aliases, a recursive alias, or a document that expands past ``MAX_NODES`` values
are refused with an InputError naming the file (an alias bomb would otherwise grow without limit
when the document is copied or validated).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from sitl.errors import InputError

MAX_FILE_BYTES = 1_000_000
MAX_ALIASES = 64
MAX_NODES = 200_000


class _TooComplex(yaml.YAMLError):
    pass


class _BoundedLoader(yaml.SafeLoader):
    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._aliases = 0
        self._open: set[str] = set()

    def compose_node(self, parent, index):  # noqa: ANN001, ANN201 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            anchor = self.peek_event().anchor
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _TooComplex(f"more than {MAX_ALIASES} aliases")
            if anchor in self._open:
                raise _TooComplex(f"the alias *{anchor} refers to the node that contains it")
            return super().compose_node(parent, index)
        anchor = getattr(self.peek_event(), "anchor", None)
        if anchor is not None:
            self._open.add(anchor)
        try:
            return super().compose_node(parent, index)
        finally:
            if anchor is not None:
                self._open.discard(anchor)


def _count_nodes(value: Any, budget: int) -> int:
    """Values in the document with aliases expanded, stopping once past ``budget``."""
    stack, n = [value], 0
    while stack:
        v = stack.pop()
        n += 1
        if n > budget:
            return n
        if isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)
    return n


def parse_yaml(text: str, source: str, where: str = "") -> Any:
    """Parse YAML text; InputError naming ``source`` (and ``where``, e.g. the --set key) on failure."""
    try:
        doc = yaml.load(text, Loader=_BoundedLoader)  # noqa: S506 - a SafeLoader subclass
    except _TooComplex as exc:
        raise InputError(source, where, f"YAML too complex: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(source, where or at, f"invalid YAML: {problem}" + (f" at {at}" if where and at else "")) \
            from None
    if _count_nodes(doc, MAX_NODES) > MAX_NODES:
        raise InputError(source, where, f"YAML too complex: more than {MAX_NODES} values once aliases are expanded")
    return doc


def load_yaml(path: Path) -> Any:
    """Read and parse a YAML file (see the module's bounds)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "", "no such file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError(str(path), "", f"file is {size} bytes; at most {MAX_FILE_BYTES} expected")
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(str(path), "", f"cannot be read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(str(path), f"byte {exc.start}", "not UTF-8 text (save the file as UTF-8)") from None
    return parse_yaml(text, str(path))
