"""MAVLink 2 message signing: key files, the signing clock, and a signature check that keeps a
stream's replay protection out of an attacker's reach.

Key files (``load_signing_key``) come in two forms, told apart by their content, never by name:

- **A passphrase**: a text file, printable ASCII, one word (surrounding whitespace and the final
  newline are ignored). The key is its SHA-256, as MAVProxy's ``signing setup PASSPHRASE`` derives
  it (``hashlib.sha256(passphrase.encode("ascii")).digest()``), so a ground station set up with the
  same passphrase talks to us. A 32-character passphrase is a passphrase, never a raw key.
- **A raw key**: exactly 32 bytes that are *not* text, i.e. not valid UTF-8 made of printable
  characters and whitespace (``os.urandom(32)`` gives such a file except with a chance below
  1e-11; if yours reads as text, draw another). This is what pymavlink's ``setup_signing`` takes
  as ``secret_key``.

Anything else (empty, 31 bytes of binary, non-ASCII text, two words, a folder, an unreadable or
missing file) raises ``SigningKeyError`` naming the file and what was expected.

The signing clock counts 10 us units since 2015-01-01 00:00 UTC from the real time, as the
MAVLink signing spec asks, so timestamps from an earlier process are older than ours.

pymavlink 2.4.50's ``MAVLink.check_signature`` stores a stream's timestamp *before* it checks the
signature: one forged packet stamped near 2**48 then makes every later, correctly signed packet
on that (link id, system, component) look like a replay. ``SignatureVerifier.check`` verifies
first and only then moves the stream's timestamp; it also refuses anything stamped before this
process started (less a window for clock skew), so a capture from an earlier process is refused.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01 00:00:00 UTC
TICKS_PER_S = 100_000  # the timestamp counts 10 us units
MAX_TIMESTAMP = 2**48 - 1  # six bytes on the wire
REPLAY_WINDOW_S = 60.0  # the spec's allowance for a new stream behind our clock
KEY_BYTES = 32
MAX_KEY_FILE_BYTES = 4096  # a passphrase file is a line; anything bigger is not a key file
SIGNATURE_BLOCK_BYTES = 13  # link id (1), timestamp (6), signature (6)


class SigningKeyError(ValueError):
    """A signing key file that cannot be used; the message names the file and what was expected."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: signing key: {problem}")


def signing_timestamp(unix_s: float) -> int:
    """The MAVLink 2 signing timestamp (10 us units since 2015-01-01 UTC) for a Unix time."""
    if not math.isfinite(unix_s):
        raise ValueError(f"signing clock: not a finite time ({unix_s})")
    ticks = int((unix_s - SIGNING_EPOCH_UNIX_S) * TICKS_PER_S)
    return min(max(ticks, 0), MAX_TIMESTAMP)


def passphrase_to_key(passphrase: str) -> bytes:
    """The 32-byte key MAVProxy's ``signing setup PASSPHRASE`` derives: SHA-256 of the ASCII text."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def _as_text(raw: bytes) -> str | None:
    """The file as text if it is UTF-8 of printable characters and whitespace, else None."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None
    return text if all(c.isprintable() or c.isspace() for c in text) else None


def load_signing_key(path: str | Path) -> bytes:
    """Read a signing key file (a passphrase, or a raw 32-byte binary key; see the module
    docstring) and return the 32-byte key. Raises SigningKeyError naming the file."""
    p = Path(path)
    try:
        if not p.exists():
            raise SigningKeyError(path, "no such file")
        if not p.is_file():
            raise SigningKeyError(path, "not a regular file")
        with p.open("rb") as f:
            raw = f.read(MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise SigningKeyError(path, f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise SigningKeyError(path, f"larger than {MAX_KEY_FILE_BYTES} bytes; expected a passphrase or a 32-byte key")
    if not raw:
        raise SigningKeyError(path, "the file is empty; expected a passphrase or a 32-byte key")
    text = _as_text(raw)
    if text is None:
        if len(raw) == KEY_BYTES:
            return raw
        raise SigningKeyError(
            path, f"{len(raw)} bytes of binary; a raw key is exactly {KEY_BYTES} bytes (or use a passphrase text file)"
        )
    word = text.strip()
    if not word:
        raise SigningKeyError(path, "only whitespace; expected a passphrase")
    if any(c.isspace() for c in word):
        raise SigningKeyError(path, "the passphrase has whitespace in it; MAVProxy's `signing setup` takes one word")
    if not word.isascii():
        raise SigningKeyError(path, "the passphrase is not ASCII; MAVProxy hashes it as ASCII")
    return passphrase_to_key(word)


@dataclass(frozen=True)
class Verdict:
    ok: bool
    kind: str  # "ok", "bad_signature", "replay", "short"
    reason: str


@dataclass
class SignatureVerifier:
    """Checks signed MAVLink 2 packets against ``key``; remembers each stream's last timestamp.

    ``not_before`` is a signing timestamp: anything older is refused whatever its stream (set it
    to this process's start less ``REPLAY_WINDOW_S``). ``now()`` gives our own signing timestamp
    (a new stream more than the window behind it is refused, as the spec says).
    """

    key: bytes
    not_before: int
    window_ticks: int = int(REPLAY_WINDOW_S * TICKS_PER_S)
    streams: dict[tuple[int, int, int], int] = field(default_factory=dict)

    def check(self, msgbuf: bytes | bytearray, src_system: int, src_component: int, own_timestamp: int) -> Verdict:
        """Verify the signature first; only a verified packet may move its stream's timestamp."""
        if len(msgbuf) < SIGNATURE_BLOCK_BYTES + 12:
            return Verdict(False, "short", "signed packet too short")
        link_id = msgbuf[-13]
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        timestamp = tlow + (thigh << 32)
        expected = hashlib.sha256(self.key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            return Verdict(False, "bad_signature", "signature does not verify (wrong key or altered packet)")
        if timestamp < self.not_before:
            return Verdict(False, "replay", f"timestamp {timestamp} is from before this process started")
        stream = (link_id, src_system, src_component)
        last = self.streams.get(stream)
        if last is not None and timestamp <= last:
            return Verdict(False, "replay", f"timestamp {timestamp} not newer than the stream's {last}")
        if last is None and timestamp + self.window_ticks < own_timestamp:
            return Verdict(False, "replay", f"new stream stamped {timestamp}, over a minute behind our clock")
        self.streams[stream] = timestamp
        return Verdict(True, "ok", "")
