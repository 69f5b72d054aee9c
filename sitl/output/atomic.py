"""Writing files and folders so that a reader never sees half of one.

One helper for files (:func:`atomic_write`: a hidden temporary beside the target, then a rename)
and one for folders (:func:`staged_folder`: build a hidden sibling, then swap it in). Temporary
names carry the writing process's id; a failure removes the process's own temporaries, and
:func:`remove_stale` removes only those whose process is gone (never a live writer's).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

Payload = bytes | str | Callable[[Path], None]


def _tmp_prefix(target: Path) -> str:
    return f".{target.name}.tmp-{os.getpid()}-"


def atomic_write(path: str | os.PathLike, payload: Payload, mode: int = 0o644) -> Path:
    """Write ``payload`` (bytes, text as UTF-8, or a function writing the file at the path it is
    given) to ``path`` atomically. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=_tmp_prefix(path))
    tmp = Path(name)
    try:
        if callable(payload):
            os.close(fd)
            payload(tmp)
        else:
            with os.fdopen(fd, "wb") as fh:
                fh.write(payload.encode("utf-8") if isinstance(payload, str) else payload)
        os.chmod(tmp, mode)  # mkstemp makes it private; an output is for everyone to read
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


@contextlib.contextmanager
def staged_folder(target: str | os.PathLike, keep_existing: bool = False) -> Iterator[Path]:
    """Yield an empty hidden folder beside ``target``; on success it replaces ``target`` whole
    (with ``keep_existing``, it starts as a copy of ``target``). On failure it is removed and
    ``target`` is left as it was."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=_tmp_prefix(target)))
    try:
        if keep_existing and target.is_dir():
            shutil.rmtree(staging)
            shutil.copytree(target, staging)
        yield staging
        os.chmod(staging, 0o755)
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=_tmp_prefix(target)))
            os.replace(target, old / "x")
            os.replace(staging, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, target)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


_PID = re.compile(r"\.tmp-(\d+)-")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(folder: str | os.PathLike) -> int:
    """Remove temporaries in ``folder`` left by processes that no longer run (killed writers).
    Returns how many were removed."""
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    n = 0
    for p in folder.iterdir():
        m = _PID.search(p.name)
        if p.name.startswith(".") and m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            n += 1
    return n
