"""A MAVLink 2 endpoint over a byte transport: pymavlink's encoder/decoder, message signing, a
telemetry log, and counters for what was rejected.

Transports are datagram-like: ``send(bytes)`` and ``receive() -> list[bytes]``, non-blocking.
Lockstep runs use ``MemoryPipe`` (encoded bytes through deques, deterministic); live runs use UDP
on loopback or a network. The same endpoint code runs over both.

Under load the work per call is bounded, so that no traffic can put the autopilot's clock behind:
the UDP server keeps a bounded table of peers (silent ones expire, new ones beyond the bound are
refused), rate-limits each peer with a token bucket and reads at most a fixed number of datagrams
per call; the endpoint decodes at most ``max_messages_per_poll`` messages per poll. Everything
dropped is counted in ``Endpoint.counters`` (plain ints, written into result.json by the hall).
"""

from __future__ import annotations

import os
import socket
import struct
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from autopilot_stub.signing import KEY_BYTES, REPLAY_WINDOW_S, TICKS_PER_S, SignatureVerifier, signing_timestamp

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

# Load limits. A live peer (ground station, onboard computer) sends a few tens of messages a
# second; a mission upload one item per request. These bounds leave room for that and no more.
MAX_PEERS = 16
PEER_TIMEOUT_S = 15.0  # a peer not heard for this long is forgotten (heartbeats come at 1 Hz)
PEER_RATE_HZ = 200.0  # sustained datagrams per second per peer
PEER_BURST = 400  # token-bucket depth
MAX_DATAGRAMS_PER_RECEIVE = 512  # per call; the rest wait in the socket buffer (the kernel drops beyond it)
MAX_MESSAGES_PER_POLL = 128  # decoded per autopilot tick; the rest of that tick's traffic is dropped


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


@dataclass
class TransportStats:
    """What a transport refused, as plain ints (copied into ``Endpoint.counters``)."""

    peers_rejected: int = 0  # datagrams from a new peer while the table was full
    peers_expired: int = 0
    rate_limited: int = 0  # datagrams over a peer's token bucket


class _Bucket:
    __slots__ = ("last_heard_s", "tokens", "updated_s")

    def __init__(self, now_s: float, burst: float) -> None:
        self.last_heard_s = now_s
        self.updated_s = now_s
        self.tokens = burst


class PeerTable:
    """Who may talk to the server: at most ``max_peers`` addresses, each forgotten after
    ``timeout_s`` of silence, each held to ``rate_hz`` datagrams per second (bursts of ``burst``).

    When the table is full a new address is refused rather than an old one evicted: a flood of
    fresh source ports must not push out the ground station or the onboard computer, which keep
    their places by talking at least every ``timeout_s``.
    """

    def __init__(self, max_peers: int = MAX_PEERS, timeout_s: float = PEER_TIMEOUT_S, rate_hz: float = PEER_RATE_HZ,
                 burst: int = PEER_BURST) -> None:
        if max_peers < 1 or not timeout_s > 0 or not rate_hz > 0 or burst < 1:
            raise ValueError("PeerTable: max_peers, timeout_s, rate_hz and burst must be positive")
        self.max_peers = max_peers
        self.timeout_s = float(timeout_s)
        self.rate_hz = float(rate_hz)
        self.burst = float(burst)
        self._peers: OrderedDict[tuple[str, int], _Bucket] = OrderedDict()  # least recently heard first
        self.stats = TransportStats()

    def __len__(self) -> int:
        return len(self._peers)

    @property
    def addresses(self) -> list[tuple[str, int]]:
        return list(self._peers)

    def expire(self, now_s: float) -> None:
        while self._peers:
            addr, b = next(iter(self._peers.items()))
            if now_s - b.last_heard_s < self.timeout_s:
                return
            del self._peers[addr]
            self.stats.peers_expired += 1

    def forget(self, addr: tuple[str, int]) -> None:
        self._peers.pop(addr, None)

    def admit(self, addr: tuple[str, int], now_s: float) -> bool:
        """Whether a datagram from ``addr`` arriving at ``now_s`` may be processed (counted if not)."""
        b = self._peers.get(addr)
        if b is None:
            self.expire(now_s)
            if len(self._peers) >= self.max_peers:
                self.stats.peers_rejected += 1
                return False
            b = self._peers[addr] = _Bucket(now_s, self.burst)
        else:
            self._peers.move_to_end(addr)
            b.tokens = min(self.burst, b.tokens + (now_s - b.updated_s) * self.rate_hz)
            b.updated_s = now_s
        b.last_heard_s = now_s
        if b.tokens < 1.0:
            self.stats.rate_limited += 1
            return False
        b.tokens -= 1.0
        return True


class UdpServer:
    """Listens on a UDP port and answers every admitted peer that has sent it something (like a
    flight controller's telemetry port shared by a ground station and a companion computer).

    Binding a port another process holds is an error (no SO_REUSEADDR: two autopilots must not
    share a port and split its traffic)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 14550, peers: PeerTable | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 max_datagrams_per_receive: int = MAX_DATAGRAMS_PER_RECEIVE) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.peer_table = peers if peers is not None else PeerTable()
        self.clock = clock
        self.max_datagrams_per_receive = max_datagrams_per_receive

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    @property
    def peers(self) -> list[tuple[str, int]]:
        return self.peer_table.addresses

    @property
    def stats(self) -> TransportStats:
        return self.peer_table.stats

    def send(self, data: bytes) -> None:
        for peer in self.peer_table.addresses:
            try:
                self.sock.sendto(data, peer)
            except OSError:
                self.peer_table.forget(peer)

    def receive(self) -> list[bytes]:
        out = []
        now = self.clock()
        self.peer_table.expire(now)
        for _ in range(self.max_datagrams_per_receive):
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionResetError:
                continue
            if self.peer_table.admit(addr, now):
                out.append(data)
        return out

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
    """Plain ints, written as they are into result.json."""

    received: int = 0
    sent: int = 0
    bad_packets: int = 0  # CRC errors, garbage, truncated frames
    rejected_signature: int = 0  # all signature rejections when signing is on (the three below)
    rejected_unsigned: int = 0
    rejected_bad_signature: int = 0  # wrong key, altered packet
    rejected_replay: int = 0  # stamped before this process, or not newer than its stream
    dropped_overload: int = 0  # messages and datagrams over the per-poll bound, never decoded
    rate_limited: int = 0  # datagrams over a peer's rate (UDP)
    peers_rejected: int = 0  # datagrams from new peers while the peer table was full (UDP)
    peers_expired: int = 0  # peers forgotten after silence (UDP)
    rejected_command: int = 0  # COMMAND_LONG/INT answered other than ACCEPTED
    rejected_param: int = 0  # PARAM_SET refused (unknown name, not finite, out of bounds)
    rejected_mission: int = 0  # mission protocol messages refused (MISSION_ACK errors, stray items)
    handler_errors: int = 0  # a handler that raised (a bug: caught so that the run goes on)


class _MAVLink(mavlink.MAVLink):
    """pymavlink's codec with the signature check replaced (see autopilot_stub.signing): the
    stream's timestamp moves only after the signature verifies."""

    verifier: SignatureVerifier | None = None
    last_signature_failure: str | None = None  # the kind of the last refused signature
    signing_clock: Callable[[], float] = staticmethod(time.time)

    def send(self, mavmsg, force_mavlink1: bool = False) -> None:
        if self.signing.sign_outgoing:
            # Stamp from the real time, never backwards (pymavlink adds one per signed packet).
            self.signing.timestamp = max(self.signing.timestamp, signing_timestamp(self.signing_clock()))
        super().send(mavmsg, force_mavlink1=force_mavlink1)

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        v = self.verifier
        if v is None:  # signing set up behind our back: refuse rather than trust pymavlink's check
            self.last_signature_failure = "bad_signature"
            return False
        own = max(self.signing.timestamp, signing_timestamp(self.signing_clock()))
        verdict = v.check(msgbuf, srcSystem, srcComponent, own)
        if not verdict.ok:
            self.last_signature_failure = verdict.kind
            return False
        ts = v.streams[(msgbuf[-13], srcSystem, srcComponent)]
        self.signing.timestamp = max(self.signing.timestamp, ts)  # as the spec asks
        return True


class Endpoint:
    """Encodes, decodes, signs and logs MAVLink 2 on a transport.

    ``clock()`` is simulated time (the tlog and the rejection log use it); ``signing_clock()`` is
    the real time in Unix seconds for signing timestamps (inject a fixed one for reproducible
    signed streams in tests).
    """

    def __init__(
        self,
        transport,
        system_id: int,
        component_id: int,
        tlog_path: str | Path | None = None,
        clock: Callable[[], float] | None = None,
        signing_clock: Callable[[], float] = time.time,
        max_messages_per_poll: int = MAX_MESSAGES_PER_POLL,
    ) -> None:
        self.transport = transport
        self.mav = _MAVLink(_Writer(self), srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.mav.signing_clock = signing_clock
        self.counters = Counters()
        self.clock = clock or (lambda: 0.0)
        self.signing_clock = signing_clock
        self.max_messages_per_poll = max_messages_per_poll
        self._tlog = open(tlog_path, "wb") if tlog_path else None  # noqa: SIM115 - closed in close()
        self.signing = False
        self.rejections: list[tuple[float, str]] = []

    # Signing ---------------------------------------------------------------------------------
    def setup_signing(self, key: bytes, allow_unsigned: Callable[[int], bool] | None = None,
                      replay_window_s: float = REPLAY_WINDOW_S) -> None:
        """Sign everything we send with ``key`` and accept only messages signed with it, except
        message ids for which ``allow_unsigned(msg_id)`` is true. Signed messages stamped more
        than ``replay_window_s`` before this call (the process's start, for the autopilot) are
        refused: a capture from an earlier process must not be accepted."""
        if len(key) != KEY_BYTES:
            raise ValueError(f"a MAVLink signing key is {KEY_BYTES} bytes, got {len(key)}")
        now = signing_timestamp(self.signing_clock())
        window = int(replay_window_s * TICKS_PER_S)
        s = self.mav.signing
        s.secret_key = bytes(key)
        s.sign_outgoing = True
        s.link_id = 0
        s.timestamp = now
        s.stream_timestamps = {}  # unused: our verifier keeps the streams
        s.allow_unsigned_callback = (lambda _mav, msg_id: bool(allow_unsigned(msg_id))) if allow_unsigned else None
        self.mav.verifier = SignatureVerifier(bytes(key), not_before=max(0, now - window), window_ticks=window)
        self.signing = True

    # Sending and receiving --------------------------------------------------------------------
    def _emit(self, buf: bytes) -> None:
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
        """Decode what has arrived, at most ``max_messages_per_poll`` messages (the rest of this
        poll's datagrams are dropped and counted). Garbage and bad signatures are counted, never
        raised."""
        out: list[mavlink.MAVLink_message] = []
        datagrams = self.transport.receive()
        for i, datagram in enumerate(datagrams):
            if len(out) >= self.max_messages_per_poll:
                self.counters.dropped_overload += len(datagrams) - i
                break
            out.extend(self._decode(datagram, self.max_messages_per_poll - len(out)))
        stats = getattr(self.transport, "stats", None)
        if isinstance(stats, TransportStats):
            self.counters.rate_limited = stats.rate_limited
            self.counters.peers_rejected = stats.peers_rejected
            self.counters.peers_expired = stats.peers_expired
        return out

    def _reset_parser(self) -> None:
        self.mav.buf, self.mav.buf_index = bytearray(), 0
        self.mav.expected_length = mavlink.HEADER_LEN_V1 + 2

    def _next(self, data: bytes) -> mavlink.MAVLink_message | None:
        self.mav.last_signature_failure = None
        return self.mav.parse_char(data)

    def _decode(self, data: bytes, budget: int) -> list[mavlink.MAVLink_message]:
        msgs: list[mavlink.MAVLink_message] = []
        try:
            # One message per parse_char call, so that each refused signature is matched to its
            # packet; at most ``budget`` messages from this datagram.
            msg = self._next(data)
            while msg is not None:
                self._accept(msg, msgs)
                if len(msgs) >= budget:
                    if self.mav.buf_len() > 0:
                        self.counters.dropped_overload += 1  # the rest of this datagram
                    self._reset_parser()
                    return msgs
                msg = self._next(b"")
        except (mavlink.MAVError, struct.error, IndexError, ValueError):
            # robust_parsing turns most faults into BAD_DATA; anything else drops the datagram.
            self.counters.bad_packets += 1
            self._reset_parser()
            return msgs
        if self.mav.buf_len() > 0:
            # MAVLink over datagrams puts whole packets in each one: a partial packet left at the
            # end is truncated, and must not swallow the start of the next datagram.
            self.counters.bad_packets += 1
            self._reset_parser()
        return msgs

    def _accept(self, msg: mavlink.MAVLink_message, msgs: list) -> None:
        if msg.get_type() == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self._reject(self.mav.last_signature_failure or "unsigned")
            else:
                self.counters.bad_packets += 1
            return
        self.counters.received += 1
        self._log(msg.get_msgbuf())
        msgs.append(msg)

    _REJECTION_TEXT = {
        "unsigned": "rejected: unsigned message",
        "bad_signature": "rejected: signature does not verify",
        "replay": "rejected: replayed or stale timestamp",
        "short": "rejected: signed packet too short",
    }

    def _reject(self, kind: str) -> None:
        c = self.counters
        c.rejected_signature += 1
        if kind == "unsigned":
            c.rejected_unsigned += 1
        elif kind == "replay":
            c.rejected_replay += 1
        else:
            c.rejected_bad_signature += 1
        if len(self.rejections) < 1000:  # a flood must not grow the log without bound
            self.rejections.append((round(self.clock(), 4), self._REJECTION_TEXT.get(kind, f"rejected: {kind}")))

    def close(self) -> None:
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
        self.transport.close()
