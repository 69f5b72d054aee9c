"""A MAVLink 2 endpoint over a byte transport: pymavlink's encoder/decoder, message signing, a
telemetry log, and counters for what was rejected.

Transports are datagram-like: ``send(bytes)`` and ``receive() -> list[bytes]``, non-blocking.
Lockstep runs use ``MemoryPipe`` (encoded bytes through deques, deterministic); live runs use UDP
on loopback or a network. The same endpoint code runs over both.
"""

from __future__ import annotations

import os
import socket
import struct
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

# Signing timestamps count 10 us units since 2015-01-01; lockstep runs start at this fixed epoch
# plus simulated time so that signed streams are reproducible.
SIGNING_EPOCH_S = 1_700_000_000 - 1_420_070_400


class MemoryPipe:
    """One end of an in-memory datagram link; ``MemoryPipe.pair()`` gives two connected ends."""

    def __init__(self) -> None:
        self._inbox: deque[bytes] = deque()
        self.peer: MemoryPipe | None = None

    @classmethod
    def pair(cls) -> tuple[MemoryPipe, MemoryPipe]:
        a, b = cls(), cls()
        a.peer, b.peer = b, a
        return a, b

    def send(self, data: bytes) -> None:
        if self.peer is not None:
            self.peer._inbox.append(bytes(data))

    def receive(self) -> list[bytes]:
        out = list(self._inbox)
        self._inbox.clear()
        return out

    def close(self) -> None:
        self.peer = None


class UdpServer:
    """Listens on a UDP port and answers every peer that has sent it something (like a flight
    controller's telemetry port shared by a ground station and a companion computer)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 14550) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.peers: list[tuple[str, int]] = []

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def send(self, data: bytes) -> None:
        for peer in list(self.peers):
            try:
                self.sock.sendto(data, peer)
            except OSError:
                self.peers.remove(peer)

    def receive(self) -> list[bytes]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionResetError:
                continue
            if addr not in self.peers:
                self.peers.append(addr)
            out.append(data)

    def close(self) -> None:
        self.sock.close()


class UdpClient:
    """Sends to a fixed address and receives its answers."""

    def __init__(self, host: str, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.target = (host, port)

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.target)
        except OSError:
            pass  # nobody listening yet; MAVLink is lossy by design

    def receive(self) -> list[bytes]:
        out = []
        while True:
            try:
                data, _ = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError, ConnectionResetError):
                return out
            out.append(data)

    def close(self) -> None:
        self.sock.close()


class _Writer:
    """The file-like pymavlink writes encoded messages to."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint

    def write(self, buf: bytes) -> None:
        self.endpoint._emit(bytes(buf))


@dataclass
class Counters:
    received: int = 0
    sent: int = 0
    bad_packets: int = 0  # CRC errors, garbage, truncated frames
    rejected_signature: int = 0  # unsigned or wrongly signed when signing is on


class Endpoint:
    """Encodes, decodes, signs and logs MAVLink 2 on a transport."""

    def __init__(
        self,
        transport,
        system_id: int,
        component_id: int,
        tlog_path: str | Path | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.transport = transport
        self.mav = mavlink.MAVLink(_Writer(self), srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.counters = Counters()
        self.clock = clock or (lambda: 0.0)
        self._tlog = open(tlog_path, "wb") if tlog_path else None  # noqa: SIM115 - closed in close()
        self.signing = False
        self.rejections: list[tuple[float, str]] = []

    # Signing ---------------------------------------------------------------------------------
    def setup_signing(self, key: bytes, allow_unsigned: Callable[[int], bool] | None = None) -> None:
        """Sign everything we send with ``key`` and accept only messages signed with it, except
        message ids for which ``allow_unsigned(msg_id)`` is true."""
        if len(key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, got {len(key)}")
        s = self.mav.signing
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = 0
        s.timestamp = int((SIGNING_EPOCH_S + self.clock()) * 100_000)
        s.allow_unsigned_callback = (lambda _mav, msg_id: bool(allow_unsigned(msg_id))) if allow_unsigned else None
        self.signing = True

    # Sending and receiving --------------------------------------------------------------------
    def _emit(self, buf: bytes) -> None:
        if self.signing:
            # Keep the signing clock on simulated time, monotonic as the protocol requires.
            s = self.mav.signing
            s.timestamp = max(s.timestamp, int((SIGNING_EPOCH_S + self.clock()) * 100_000))
        self.transport.send(buf)
        self.counters.sent += 1
        self._log(buf)

    def _log(self, buf: bytes) -> None:
        if self._tlog is not None:
            # The tlog format of MAVProxy and mavlogdump: 8-byte big-endian microseconds, then the
            # raw message. Simulated time from a fixed epoch keeps lockstep logs reproducible.
            usec = int((1_700_000_000 + self.clock()) * 1e6)
            self._tlog.write(struct.pack(">Q", usec) + buf)

    def poll(self) -> list[mavlink.MAVLink_message]:
        """Decode everything that has arrived. Garbage and bad signatures are counted, never
        raised."""
        out = []
        for datagram in self.transport.receive():
            out.extend(self._decode(datagram))
        return out

    def _decode(self, data: bytes) -> list[mavlink.MAVLink_message]:
        msgs = []
        try:
            decoded = self.mav.parse_buffer(data) or []
        except (mavlink.MAVError, struct.error, IndexError, ValueError):
            # robust_parsing turns most faults into BAD_DATA; anything else drops the datagram.
            self.counters.bad_packets += 1
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            return msgs
        if self.mav.buf_len() > 0:
            # MAVLink over datagrams puts whole packets in each one: a partial packet left at the
            # end is truncated, and must not swallow the start of the next datagram.
            self.counters.bad_packets += 1
            self.mav.buf, self.mav.buf_index = bytearray(), 0
        for msg in decoded:
            if msg.get_type() == "BAD_DATA":
                if "signature" in str(getattr(msg, "reason", "")).lower():
                    self._reject(f"rejected: {msg.reason}")
                else:
                    self.counters.bad_packets += 1
                continue
            self.counters.received += 1
            self._log(msg.get_msgbuf())
            msgs.append(msg)
        return msgs

    def _reject(self, why: str) -> None:
        self.counters.rejected_signature += 1
        self.rejections.append((round(self.clock(), 4), why))

    def close(self) -> None:
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
        self.transport.close()
