"""MAVLink 2 signing as the spec asks: key files (passphrases hashed as MAVProxy does, raw keys
only in the binary form), the real-time signing clock, a stream's timestamp moved only by a
verified packet, and replays from an earlier autopilot process refused."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
from link_rig import UNIX_T0, LinkRig, M

from autopilot_stub.endpoint import Endpoint, MemoryPipe, mavlink
from autopilot_stub.signing import (
    MAX_TIMESTAMP,
    SIGNING_EPOCH_UNIX_S,
    SignatureVerifier,
    SigningKeyError,
    load_signing_key,
    passphrase_to_key,
    signing_timestamp,
)

KEY = bytes(range(1, 33))
RAW_KEY = bytes.fromhex("8f1e9c03d2b7a4e6f00155aa3c7e9d21b48f6c0e93a7d5f2e1c0b9a877665544")


def went_around(rig: LinkRig) -> bool:
    # From this height the go-around ends at once (above the missed-approach height): look at the log.
    return any(e.text.endswith("-> go-around") for e in rig.ap.events)


# Key files ---------------------------------------------------------------------------------------

def test_a_passphrase_is_hashed_exactly_as_mavproxy_does(tmp_path):
    from MAVProxy.modules.mavproxy_signing import SigningModule

    f = tmp_path / "signing.txt"
    f.write_text("hunter2\n")
    assert load_signing_key(f) == SigningModule.passphrase_to_key(None, "hunter2")  # the real MAVProxy
    assert load_signing_key(f) == hashlib.sha256(b"hunter2").digest() == passphrase_to_key("hunter2")


@pytest.mark.parametrize("content", [b"a" * 32, b"b" * 31 + b"\n", b"  " + b"c" * 30, b"x" * 30 + b"\r\n"],
                         ids=["32 chars", "31 chars + newline", "spaces + 30", "30 chars + CRLF"])
def test_a_32_byte_passphrase_file_is_a_passphrase_not_a_raw_key(tmp_path, content):
    f = tmp_path / "key.bin"  # whatever the name
    f.write_bytes(content)
    assert load_signing_key(f) == hashlib.sha256(content.strip()).digest()


@pytest.mark.parametrize("raw", [KEY, RAW_KEY], ids=["bytes 1..32", "random"])
def test_a_raw_32_byte_binary_key_is_used_as_it_is(tmp_path, raw):
    f = tmp_path / "any-name"
    f.write_bytes(raw)
    assert load_signing_key(f) == raw


@pytest.mark.parametrize(("content", "words"), [
    (b"", "empty"),
    (b" \n\t\n", "only whitespace"),
    (RAW_KEY[:31], "exactly 32 bytes"),
    (RAW_KEY + b"\x00", "exactly 32 bytes"),
    (b"two words\n", "one word"),
    ("pässwörd-with-umlauts-32-bytes!".encode(), "not ASCII"),
    (b"p" * 5000, "larger than"),
])
def test_bad_key_files_raise_a_clear_error_naming_the_file(tmp_path, content, words):
    f = tmp_path / "bad.key"
    f.write_bytes(content)
    with pytest.raises(SigningKeyError) as e:
        load_signing_key(f)
    assert str(f) in str(e.value) and words in str(e.value)
    assert isinstance(e.value, ValueError)


def test_missing_folder_and_unreadable_key_files(tmp_path):
    for path, words in ((tmp_path / "nope", "no such file"), (tmp_path, "not a regular file")):
        with pytest.raises(SigningKeyError, match="signing key") as e:
            load_signing_key(path)
        assert str(path) in str(e.value) and words in str(e.value)
    # A regular file whose read fails (EIO), which even root cannot read.
    with pytest.raises(SigningKeyError, match="cannot be read"):
        load_signing_key(Path("/proc/self/mem"))


# The signing clock -------------------------------------------------------------------------------

def test_signing_timestamp_counts_10_us_since_2015_utc():
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S) == 0
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S + 1.5) == 150_000
    assert signing_timestamp(1_420_070_400 + 86_400) == 8_640_000_000  # 2015-01-02
    assert signing_timestamp(0.0) == 0 and signing_timestamp(1e12) == MAX_TIMESTAMP


def _stamp(packet: bytes) -> int:
    return int.from_bytes(packet[-12:-6], "little")


def test_outgoing_timestamps_follow_the_real_clock_and_never_go_back():
    wall = [UNIX_T0]
    sent: list[bytes] = []

    class Capture:
        def send(self, data: bytes) -> None:
            sent.append(data)

        def receive(self) -> list[bytes]:
            return []

    ep = Endpoint(Capture(), 1, 1, signing_clock=lambda: wall[0])
    ep.setup_signing(KEY)
    ep.mav.heartbeat_send(1, 3, 0, 0, 4)
    wall[0] += 10.0
    ep.mav.heartbeat_send(1, 3, 0, 0, 4)
    wall[0] -= 3600.0  # the clock steps back an hour
    ep.mav.heartbeat_send(1, 3, 0, 0, 4)
    stamps = [_stamp(p) for p in sent]
    assert stamps[0] == signing_timestamp(UNIX_T0)
    assert stamps[1] == signing_timestamp(UNIX_T0 + 10.0)
    assert stamps[2] == stamps[1] + 1  # monotonic: one more than the last, not an hour back


# Verifying ---------------------------------------------------------------------------------------

def _signed_packets(key: bytes, unix_s: float, n: int = 1, sysid: int = 1, compid: int = 191,
                    command: int = M.MAV_CMD_DO_GO_AROUND, timestamp: int | None = None) -> list[bytes]:
    """n signed COMMAND_LONGs from (sysid, compid), link id 0, as a peer would send them."""
    out: list[bytes] = []

    class Capture:
        def send(self, data: bytes) -> None:
            out.append(data)

        def receive(self) -> list[bytes]:
            return []

    ep = Endpoint(Capture(), sysid, compid, signing_clock=lambda: unix_s)
    ep.setup_signing(key)
    if timestamp is not None:
        ep.mav.signing.timestamp = timestamp
    for _ in range(n):
        ep.mav.command_long_send(1, 1, command, 0, 0, 0, 0, 0, 0, 0, 0)
    return out


def test_pymavlink_2_4_50_stock_check_is_blocked_by_one_forged_packet():
    """Why we replace it: pymavlink stores the stream's timestamp before checking the signature.
    If this starts failing, pymavlink has fixed it (the wrapper stays correct either way)."""
    forged = _signed_packets(bytes(32), UNIX_T0, timestamp=MAX_TIMESTAMP - 10)[0]
    good = _signed_packets(KEY, UNIX_T0 + 1)[0]
    stock = mavlink.MAVLink(None, 1, 1)
    stock.robust_parsing = True
    stock.signing.secret_key = KEY
    stock.signing.timestamp = signing_timestamp(UNIX_T0)
    assert stock.parse_buffer(forged)[0].get_type() == "BAD_DATA"
    assert stock.parse_buffer(good)[0].get_type() == "BAD_DATA"  # the good packet is refused: the bug


def test_a_forged_high_timestamp_does_not_block_later_signed_go_arounds():
    rig = LinkRig(signing_key=KEY)
    rig.step(5)
    transport = rig.gcs.transport
    for forged in _signed_packets(bytes(32), rig.unix_time(), n=3, timestamp=MAX_TIMESTAMP - 10):
        transport.send(forged)  # wrong key, stamped near 2**48, from the onboard computer's stream
    rig.step(2)
    assert rig.vehicle.counters.rejected_bad_signature == 3 and not went_around(rig)
    assert rig.vehicle.mav.verifier.streams == {}  # nothing stored for a packet that did not verify
    transport.send(_signed_packets(KEY, rig.unix_time())[0])
    rig.step(2)
    assert went_around(rig)
    assert rig.link.commands[-1].signed and rig.link.commands[-1].result == "ACCEPTED"


def test_a_capture_from_an_earlier_autopilot_process_is_refused():
    # Process 1 at UNIX_T0: the onboard computer's signed go-around is captured on the wire.
    first = LinkRig(signing_key=KEY)
    captured = _signed_packets(KEY, first.unix_time())
    first.gcs.transport.send(captured[0])
    first.step(2)
    assert went_around(first)  # it was a good packet there
    # Process 2 starts two minutes later; the capture is played to it.
    second = LinkRig(signing_key=KEY, unix_t0=UNIX_T0 + 120.0)
    second.gcs.transport.send(captured[0])
    second.step(2)
    assert not went_around(second)
    assert second.vehicle.counters.rejected_replay == 1 and not second.link.commands
    # ... and the onboard computer's own, fresh go-around is still executed.
    second.gcs.transport.send(_signed_packets(KEY, second.unix_time())[0])
    second.step(2)
    assert went_around(second)


def test_a_packet_stamped_years_ago_is_refused():
    rig = LinkRig(signing_key=KEY)
    rig.gcs.transport.send(_signed_packets(KEY, UNIX_T0 - 3 * 365 * 86_400)[0])
    rig.step(2)
    assert rig.vehicle.counters.rejected_replay == 1 and not went_around(rig)


def test_a_replay_within_the_same_process_is_refused():
    rig = LinkRig(signing_key=KEY)
    rig.step(5)
    rig.link.settings.lost_link_timeout_s = 60.0
    set_mode = _signed_packets(KEY, rig.unix_time(), command=M.MAV_CMD_DO_SET_MODE)[0]
    rig.gcs.transport.send(set_mode)
    rig.gcs.transport.send(set_mode)  # the same bytes again
    rig.step(2)
    assert rig.vehicle.counters.rejected_replay == 1 and len(rig.link.commands) == 1


def test_unsigned_and_wrong_key_are_counted_by_kind():
    rig = LinkRig(signing_key=KEY)
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, 0, 0, 0, 0, 0, 0, 0, 0)  # unsigned
    rig.gcs.transport.send(_signed_packets(os.urandom(32), rig.unix_time())[0])
    rig.step(2)
    c = rig.vehicle.counters
    assert (c.rejected_unsigned, c.rejected_bad_signature, c.rejected_replay, c.rejected_signature) == (1, 1, 0, 2)
    assert [why for _, why in rig.vehicle.rejections] == ["rejected: unsigned message",
                                                          "rejected: signature does not verify"]


def test_verifier_moves_a_stream_only_on_a_verified_packet():
    now = signing_timestamp(UNIX_T0)
    v = SignatureVerifier(KEY, not_before=now - 6_000_000)
    good = _signed_packets(KEY, UNIX_T0)[0]
    forged = _signed_packets(bytes(32), UNIX_T0, timestamp=MAX_TIMESTAMP - 1)[0]
    assert v.check(forged, 1, 191, now).kind == "bad_signature" and v.streams == {}
    assert v.check(good, 1, 191, now).ok and v.streams == {(0, 1, 191): _stamp(good)}
    assert v.check(good, 1, 191, now).kind == "replay"
    assert v.check(good[:10], 1, 191, now).kind == "short"


def test_signed_link_round_trip_over_memory():
    """Both ends of the rig signing with the same key: telemetry arrives signed and verified."""
    a, b = MemoryPipe.pair()
    vehicle = Endpoint(a, 1, 1, signing_clock=lambda: UNIX_T0)
    gcs = Endpoint(b, 255, 190, signing_clock=lambda: UNIX_T0 + 0.5)
    vehicle.setup_signing(KEY)
    gcs.setup_signing(KEY)
    for _ in range(3):
        vehicle.mav.heartbeat_send(1, 3, 0, 0, 4)
    msgs = gcs.poll()
    assert len(msgs) == 3 and all(m.get_signed() for m in msgs)
    assert gcs.counters.rejected_signature == 0
