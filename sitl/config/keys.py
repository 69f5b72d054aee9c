"""Reading a MAVLink signing key file for the CLI (the rules: ``autopilot_stub.signing``)."""

from __future__ import annotations

from sitl.errors import InputError


def read_signing_key(path: str, option: str = "--signing-key") -> bytes:
    """A passphrase text file (hashed with SHA-256 as MAVProxy's ``signing setup`` does) or exactly
    32 bytes of binary key; InputError naming the file otherwise."""
    from autopilot_stub.signing import SigningKeyError, load_signing_key

    try:
        return load_signing_key(path)
    except SigningKeyError as exc:
        raise InputError(exc.path, option, exc.problem) from None
