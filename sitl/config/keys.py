"""Reading a MAVLink signing key file."""

from __future__ import annotations

import hashlib
from pathlib import Path

from sitl.errors import InputError


def read_signing_key(path: str, option: str = "--signing-key") -> bytes:
    """A 32-byte binary key file, or a text file holding a passphrase (its SHA-256 is the key, as
    MAVProxy's ``signing setup PASSPHRASE`` derives it)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(path, option, "no such file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(path, option, f"cannot be read: {exc.strerror or exc}") from None
    if len(raw) == 32:
        return raw
    try:
        text = raw.decode("utf-8").strip() if raw else ""
    except UnicodeDecodeError:
        raise InputError(path, option, f"expected a 32-byte key or a UTF-8 passphrase, got {len(raw)} bytes of "
                         "binary data") from None
    if not text:
        raise InputError(path, option, "expected a 32-byte key or a passphrase, the file is empty")
    return hashlib.sha256(text.encode()).digest()
