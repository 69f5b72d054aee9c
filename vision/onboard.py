"""The companion computer's MAVLink side: telemetry in, vision figures and the land/abort command out.

:class:`OnboardComputer` sits on any datagram transport (``send(bytes)``, ``receive() -> list[bytes]``,
non-blocking): :class:`UdpTransport` here for live runs (``udpout:HOST:PORT`` as MAVProxy and
pymavlink spell it), or the rig's in-memory pipe in lockstep. Per call of :meth:`update`:

- it decodes what arrived: ATTITUDE (roll, pitch), GLOBAL_POSITION_INT (``relative_alt``: height
  above home, which the vehicle puts at the runway threshold; lat, lon: the GNSS position for the
  runway check of vision.decision), EXTENDED_SYS_STATE (landed_state
  LANDING: the approach has begun), COMMAND_ACK of its own commands, STATUSTEXT;
- it sends its HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, component 191) at 1 Hz;
- it retransmits an unacknowledged command every ``retry_period_s`` (``confirmation`` counts the
  retransmissions, as the protocol asks), giving up after ``max_sends``;
- while landing without video for ``video_timeout_s`` it feeds the pipeline "no frame" at
  ``coast_hz``, so the pipeline coasts and then reports LOST and the decision sees it.

:meth:`on_frame` runs the pipeline on a BGR frame during the landing phase, streams
NAMED_VALUE_FLOAT (``vis_conf``, ``vis_xtrk``, ``vis_hdg``, ``vis_stat``) at ``stream_hz``, and hands the
detection with the telemetry to the :class:`~vision.decision.DecisionMaker`. When it decides (once,
at the decision height) a STATUSTEXT says what and why, and the command goes out: ABORT ->
MAV_CMD_DO_GO_AROUND, LAND -> MAV_CMD_NAV_LAND ("landing confirmed" while on final).

Nothing here imports sitl/, scenes/ or autopilot_stub/: this is the onboard computer's code.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import os
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vision.decision import Action, Decision, DecisionConfig, DecisionMaker
from vision.layout import RunwayLayout
from vision.pipeline import VisionPipeline
from vision.types import Detection, Roi, Status, Telemetry

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

__all__ = ["CommandState", "OnboardComputer", "OnboardCounters", "UdpTransport", "mavlink", "parse_mavlink_url"]

M = mavlink
# Signing timestamps count 10 us units since 2015-01-01 00:00 UTC, from the real time (MAVLink 2
# signing spec): the vehicle refuses anything stamped before it started, less a minute.
SIGNING_EPOCH_UNIX_S = 1_420_070_400
_SIGNING_WINDOW_TICKS = 60 * 100_000  # a new stream may be this far behind our clock (the spec's minute)


def _signing_timestamp(unix_s: float) -> int:
    return min(max(int((unix_s - SIGNING_EPOCH_UNIX_S) * 100_000), 0), 2**48 - 1)


class _MAVLink(M.MAVLink):
    """pymavlink's codec, stamping from the real clock and checking signatures before a stream's
    timestamp moves (pymavlink 2.4.50 stores it first, so one forged packet stamped near 2**48
    would blind us to the vehicle's telemetry)."""

    signing_clock: Callable[[], float] = staticmethod(time.time)

    def send(self, mavmsg, force_mavlink1: bool = False) -> None:
        if self.signing.sign_outgoing:
            self.signing.timestamp = max(self.signing.timestamp, _signing_timestamp(self.signing_clock()))
        super().send(mavmsg, force_mavlink1=force_mavlink1)

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        key = self.signing.secret_key
        if key is None or len(msgbuf) < 25:
            return False
        expected = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            return False
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(stream)
        own = max(self.signing.timestamp, _signing_timestamp(self.signing_clock()))
        if (last is not None and timestamp <= last) or (last is None and timestamp + _SIGNING_WINDOW_TICKS < own):
            return False  # a replay, or a new stream stamped over a minute ago
        self.signing.stream_timestamps[stream] = timestamp
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True
STATUS_CODES = {Status.LOST: 0.0, Status.COASTING: 1.0, Status.TRACKING: 2.0, Status.DETECTING: 3.0}
_RESULTS = {M.MAV_RESULT_ACCEPTED: "ACCEPTED", M.MAV_RESULT_TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
            M.MAV_RESULT_DENIED: "DENIED", M.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED", M.MAV_RESULT_FAILED: "FAILED",
            M.MAV_RESULT_IN_PROGRESS: "IN_PROGRESS"}


# Transport ------------------------------------------------------------------------------------


def parse_mavlink_url(url: str) -> tuple[str, str, int]:
    """``udpout:HOST:PORT`` (send to the vehicle, which answers), ``udpin:HOST:PORT`` or ``udp:HOST:PORT``
    (listen there and answer whoever sends) -> ``(mode, host, port)``. Raises ValueError."""
    parts = str(url).split(":")
    if len(parts) != 3 or parts[0] not in ("udpout", "udpin", "udp") or not parts[1]:
        raise ValueError(f"expected udpout:HOST:PORT or udpin:HOST:PORT, got {url!r}")
    try:
        port = int(parts[2])
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise ValueError(f"port must be 1-65535, got {parts[2]!r} in {url!r}")
    return ("out" if parts[0] == "udpout" else "in"), parts[1], port


class UdpTransport:
    """MAVLink datagrams over UDP, non-blocking.

    ``udpout``: sends to the fixed address (the vehicle answers the port we send from).
    ``udpin``: binds the address and replies to the last peer heard from.
    """

    def __init__(self, url: str) -> None:
        self.mode, host, port = parse_mavlink_url(url)
        self.url = url
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.peer: tuple[str, int] | None = None
        if self.mode == "out":
            self.peer = (socket.gethostbyname(host), port)
        else:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((host, port))

    def send(self, data: bytes) -> None:
        if self.peer is None:
            return  # udpin: nobody has spoken yet
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            pass  # nobody listening yet; MAVLink is lossy by design

    def receive(self) -> list[bytes]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError, ConnectionResetError):
                return out
            if self.mode == "in":
                self.peer = addr
            out.append(data)

    def close(self) -> None:
        self.sock.close()


class _Writer:
    def __init__(self, owner: OnboardComputer) -> None:
        self.owner = owner

    def write(self, buf: bytes) -> None:
        self.owner._emit(bytes(buf))


# The computer ---------------------------------------------------------------------------------


@dataclass
class CommandState:
    """One command sent to the vehicle and what became of it."""

    command: int
    name: str
    params: tuple[float, ...]
    sent_at_s: list[float] = field(default_factory=list)
    result: int | None = None  # MAV_RESULT of the ACK, None while unanswered
    acked_at_s: float | None = None
    gave_up: bool = False

    @property
    def accepted(self) -> bool:
        return self.result == M.MAV_RESULT_ACCEPTED

    @property
    def result_name(self) -> str | None:
        return None if self.result is None else _RESULTS.get(self.result, str(self.result))

    def as_dict(self) -> dict[str, object]:
        return {"command": self.name, "sends": len(self.sent_at_s), "sent_at_s": self.sent_at_s,
                "result": self.result_name, "acked_at_s": self.acked_at_s, "gave_up": self.gave_up}


@dataclass
class OnboardCounters:
    received: int = 0
    sent: int = 0
    bad_packets: int = 0
    rejected_signature: int = 0
    heartbeats_sent: int = 0
    frames: int = 0  # frames processed by the pipeline
    frames_skipped: int = 0  # frames before the landing phase (not processed)
    missing_frames: int = 0  # "no frame" steps fed to the pipeline while the video was lost
    named_values_sent: int = 0
    command_sends: int = 0


class OnboardComputer:
    """The vision computer's MAVLink peer of the autopilot (see the module docstring).

    Args:
        transport: ``send(bytes)`` / ``receive() -> list[bytes]``, non-blocking.
        pipeline: the vision pipeline (frames BGR, of its intrinsics' size).
        decision_cfg: when and how to decide (decision height, window, limits).
        system_id, component_id: our MAVLink address (the vehicle's system, component 191).
        clock: seconds, monotonic; simulated time in lockstep.
        target_system, target_component: the autopilot's address.
        stream_hz: NAMED_VALUE_FLOAT rate; 0 turns it off.
        video_timeout_s: no frame for this long while landing means the video is lost.
        coast_hz: rate of the "no frame" steps fed to the pipeline while the video is lost.
        retry_period_s, max_sends: command retransmission.
        process_before_landing: also run the pipeline before the landing phase (costs CPU).
        redetect_after_decision_every: once the decision is made, a lost runway is looked for on
            every this many frames only (``PipelineConfig.lost_redetect_every``), from the first
            failed re-detection on. The decision is
            final, so nothing downstream changes; below the decision height the reference bank
            rarely matches, and a failed re-detection every frame (~45 ms at 1280x720) would leave
            the module behind a 30 fps stream. 1 keeps re-detecting on every frame.
        lost_video_from: ``"landing"``: no frame within ``video_timeout_s`` of the landing phase's start
            is lost video; ``"first_frame"``: before the first frame there is no video to lose (a
            camera that starts late) until the decision height, where no video at all still aborts.
        layout: the intended runway's threshold and its neighbours (``RunwayLayout.from_meta`` of the
            bank's meta): with GNSS (GLOBAL_POSITION_INT lat/lon) the decision checks that the runway
            tracked is the intended one (vision.decision).
    """

    def __init__(
        self,
        transport: object,
        pipeline: VisionPipeline,
        decision_cfg: DecisionConfig | None = None,
        system_id: int = 1,
        component_id: int = M.MAV_COMP_ID_ONBOARD_COMPUTER,
        clock: Callable[[], float] = time.monotonic,
        *,
        target_system: int = 1,
        target_component: int = 1,
        stream_hz: float = 5.0,
        heartbeat_hz: float = 1.0,
        video_timeout_s: float = 1.0,
        coast_hz: float = 10.0,
        retry_period_s: float = 0.5,
        max_sends: int = 5,
        process_before_landing: bool = False,
        lost_video_from: str = "landing",
        redetect_after_decision_every: int = 10,
        on_statustext: Callable[[int, str], None] | None = None,
        layout: RunwayLayout | None = None,
    ) -> None:
        if retry_period_s <= 0 or max_sends < 1 or video_timeout_s <= 0 or coast_hz <= 0 or heartbeat_hz <= 0:
            raise ValueError("retry_period_s, video_timeout_s, coast_hz, heartbeat_hz must be > 0 and max_sends >= 1")
        if lost_video_from not in ("landing", "first_frame"):
            raise ValueError(f"lost_video_from must be 'landing' or 'first_frame', got {lost_video_from!r}")
        if int(redetect_after_decision_every) != redetect_after_decision_every or redetect_after_decision_every < 1:
            raise ValueError("redetect_after_decision_every must be an integer >= 1, "
                             f"got {redetect_after_decision_every}")
        self.redetect_after_decision_every = int(redetect_after_decision_every)
        self.lost_video_from = lost_video_from
        self.transport = transport
        self.pipeline = pipeline
        self.layout = layout
        self.decision_maker = DecisionMaker(decision_cfg, layout)
        self.clock = clock
        self.target = (int(target_system), int(target_component))
        self.stream_hz = float(stream_hz)
        self.heartbeat_period_s = 1.0 / heartbeat_hz
        self.video_timeout_s = float(video_timeout_s)
        self.coast_period_s = 1.0 / coast_hz
        self.retry_period_s = float(retry_period_s)
        self.max_sends = int(max_sends)
        self.process_before_landing = process_before_landing
        self.on_statustext = on_statustext
        self.mav = _MAVLink(_Writer(self), srcSystem=int(system_id), srcComponent=int(component_id))
        self.mav.robust_parsing = True
        self.signing = False
        self.counters = OnboardCounters()
        # What the vehicle told us
        self.roll_deg = 0.0
        self.pitch_deg = 0.0
        self.attitude_seen = False  # roll and pitch above are placeholders until ATTITUDE arrives
        self.relative_alt_m: float | None = None
        self.crab_deg: float | None = None
        self.lat_deg: float | None = None
        self.lon_deg: float | None = None
        self.landed_state: int | None = None
        self.vehicle_seen = False
        self.last_vehicle_s: float | None = None
        self.statustexts: list[tuple[float, int, str]] = []
        # What we did
        self.detections: list[Detection] = []
        self.decision: Decision | None = None
        self.decision_time_s: float | None = None
        self.command: CommandState | None = None
        self.video_lost = False
        self._last_frame_s: float | None = None
        self._landing_since_s: float | None = None
        self._next_heartbeat_s: float | None = None
        self._next_stream_s = 0.0
        self._next_coast_s = 0.0

    # Properties ----------------------------------------------------------------------------------

    @property
    def landing(self) -> bool:
        return self.landed_state == M.MAV_LANDED_STATE_LANDING

    @property
    def done(self) -> bool:
        """The decision is made and its command answered (accepted or not), or given up on."""
        c = self.command
        return c is not None and (c.result not in (None, M.MAV_RESULT_IN_PROGRESS) or c.gave_up)

    @property
    def acknowledged(self) -> bool:
        return self.command is not None and self.command.accepted

    def telemetry(self, now_s: float | None = None) -> Telemetry:
        h = self.relative_alt_m
        gnss = None
        if self.layout is not None and self.lat_deg is not None and self.lon_deg is not None:
            gnss = self.layout.lateral_offset_m(self.lat_deg, self.lon_deg)
        return Telemetry(self.roll_deg, self.pitch_deg, None if h is None else max(0.0, h),
                         self.clock() if now_s is None else now_s, self.crab_deg, gnss,
                         attitude_known=self.attitude_seen)

    # Signing -------------------------------------------------------------------------------------

    def setup_signing(self, key: bytes, allow_unsigned: Callable[[int], bool] | None = None,
                      signing_clock: Callable[[], float] = time.time) -> None:
        """Sign what we send with the 32-byte ``key``; accept only messages signed with it (except
        message ids for which ``allow_unsigned(msg_id)`` is true, e.g. RADIO_STATUS).
        ``signing_clock()`` is the real time in Unix seconds (injectable for tests)."""
        if len(key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, got {len(key)}")
        s = self.mav.signing
        s.secret_key = bytes(key)
        s.sign_outgoing = True
        s.link_id = 0
        self.mav.signing_clock = signing_clock
        s.timestamp = _signing_timestamp(signing_clock())
        s.stream_timestamps = {}
        s.allow_unsigned_callback = (lambda _mav, msg_id: bool(allow_unsigned(msg_id))) if allow_unsigned else None
        self.signing = True

    # Sending -------------------------------------------------------------------------------------

    def _emit(self, buf: bytes) -> None:
        self.transport.send(buf)  # type: ignore[attr-defined]
        self.counters.sent += 1

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self.mav.statustext_send(severity, text.encode()[:50])

    def _heartbeat(self) -> None:
        self.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        self.counters.heartbeats_sent += 1

    def _send_command(self, now_s: float) -> None:
        c = self.command
        assert c is not None
        p = list(c.params) + [0.0] * (7 - len(c.params))
        self.mav.command_long_send(self.target[0], self.target[1], c.command, min(len(c.sent_at_s), 255), *p)
        c.sent_at_s.append(round(now_s, 4))
        self.counters.command_sends += 1

    def _stream(self, det: Detection, now_s: float) -> None:
        if self.stream_hz <= 0 or now_s + 1e-9 < self._next_stream_s:
            return
        self._next_stream_s = max(self._next_stream_s + 1.0 / self.stream_hz, now_s)
        t_ms = int(now_s * 1000) & 0xFFFFFFFF
        values = {"vis_conf": det.confidence, "vis_stat": STATUS_CODES[det.status],
                  "vis_xtrk": det.lateral_offset_m, "vis_hdg": det.heading_error_deg}
        for name, value in values.items():
            v = math.nan if value is None else float(value)
            self.mav.named_value_float_send(t_ms, name.encode(), v)
            self.counters.named_values_sent += 1

    # Receiving -----------------------------------------------------------------------------------

    def _poll(self, now_s: float) -> None:
        for datagram in self.transport.receive():  # type: ignore[attr-defined]
            try:
                msgs = self.mav.parse_buffer(datagram) or []
            except (M.MAVError, struct.error, IndexError, ValueError):
                self.counters.bad_packets += 1
                self.mav.buf, self.mav.buf_index = bytearray(), 0
                continue
            if self.mav.buf_len() > 0:  # a datagram holds whole packets: a partial one is truncated
                self.counters.bad_packets += 1
                self.mav.buf, self.mav.buf_index = bytearray(), 0
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    if "signature" in str(getattr(msg, "reason", "")).lower():
                        self.counters.rejected_signature += 1
                    else:
                        self.counters.bad_packets += 1
                    continue
                self.counters.received += 1
                self._handle(msg, now_s)

    def _handle(self, msg: mavlink.MAVLink_message, now_s: float) -> None:
        if (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return  # a ground station or another component
        self.vehicle_seen = True
        self.last_vehicle_s = now_s
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.roll_deg = _clamp_deg(math.degrees(msg.roll))
            self.pitch_deg = _clamp_deg(math.degrees(msg.pitch))
            self.attitude_seen = True
        elif kind == "GLOBAL_POSITION_INT":
            self.relative_alt_m = msg.relative_alt / 1000.0
            if msg.lat != 0 or msg.lon != 0:  # 0, 0: no fix (MAVLink's "unknown")
                self.lat_deg, self.lon_deg = msg.lat / 1e7, msg.lon / 1e7
            # Crab angle from GNSS: heading against the ground track (only meaningful when moving).
            if math.hypot(msg.vx, msg.vy) > 500 and msg.hdg != 65535:
                track = math.degrees(math.atan2(msg.vy, msg.vx))
                self.crab_deg = (msg.hdg / 100.0 - track + 180.0) % 360.0 - 180.0
        elif kind == "EXTENDED_SYS_STATE":
            was = self.landing
            self.landed_state = int(msg.landed_state)
            if self.landing and not was:
                self._landing_since_s = now_s
        elif kind == "COMMAND_ACK":
            c = self.command
            if c is not None and msg.command == c.command and c.result in (None, M.MAV_RESULT_IN_PROGRESS):
                c.result = int(msg.result)
                c.acked_at_s = round(now_s, 4)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.statustexts.append((round(now_s, 4), int(msg.severity), text.rstrip("\x00")))
            if self.on_statustext is not None:
                self.on_statustext(int(msg.severity), text)

    # The loop ------------------------------------------------------------------------------------

    def update(self, now_s: float | None = None) -> None:
        """Handle what arrived; send the heartbeat, retries and the lost-video steps that are due."""
        now = self.clock() if now_s is None else float(now_s)
        self._poll(now)
        if self._next_heartbeat_s is None or now + 1e-9 >= self._next_heartbeat_s:
            self._heartbeat()
            nxt = (self._next_heartbeat_s or now) + self.heartbeat_period_s
            self._next_heartbeat_s = nxt if nxt > now else now + self.heartbeat_period_s
        self._retry(now)
        self._check_video(now)

    def _retry(self, now: float) -> None:
        c = self.command
        if c is None or c.result is not None or c.gave_up:
            return
        if now - c.sent_at_s[-1] + 1e-9 < self.retry_period_s:
            return
        if len(c.sent_at_s) >= self.max_sends:
            c.gave_up = True
            self.statustext(f"vision: {c.name} not acknowledged", M.MAV_SEVERITY_WARNING)
            return
        self._send_command(now)

    def _check_video(self, now: float) -> None:
        if not self.landing or self.decision is not None:
            return
        since = self._last_frame_s
        if since is None:
            h = self.relative_alt_m
            at_dh = h is not None and h <= self.decision_maker.config.decision_height_m
            if self.lost_video_from == "first_frame" and not at_dh:
                return
            since = self._landing_since_s
        if since is None or now - since < self.video_timeout_s:
            return
        if not self.video_lost:
            self.video_lost = True
            self.statustext("vision: video lost", M.MAV_SEVERITY_WARNING)
        if now + 1e-9 < self._next_coast_s:
            return
        self._next_coast_s = now + self.coast_period_s
        self.counters.missing_frames += 1
        self._process(None, now)

    def on_frame(self, frame_bgr: np.ndarray | None, time_s: float | None = None,
                 roi: Roi | None = None) -> Detection | None:
        """Run the pipeline on one frame (BGR, the intrinsics' size; None for a frame that did not
        decode). Returns the detection, or None before the landing phase. ``roi``: a runway RoI
        given from outside (e.g. the ground truth, to evaluate the edge stages alone)."""
        now = self.clock() if time_s is None else float(time_s)
        self._last_frame_s = now
        if not self.landing and not self.process_before_landing:
            self.counters.frames_skipped += 1
            return None
        if self.video_lost:
            self.video_lost = False
            self.statustext("vision: video back", M.MAV_SEVERITY_NOTICE)
        self.counters.frames += 1
        return self._process(frame_bgr, now, roi)

    def _process(self, frame: np.ndarray | None, now: float, roi: Roi | None = None) -> Detection:
        tel = self.telemetry(now)
        det = self.pipeline.process(frame, tel, roi=roi)
        self.detections.append(det)
        self._stream(det, now)
        decision = self.decision_maker.update(det, tel if self.landing else None)
        if decision is not None:
            self._decided(decision, now)
        return det

    def _decided(self, d: Decision, now: float) -> None:
        self.decision = d
        p = self.pipeline
        p.lost_redetect_every = max(p.lost_redetect_every, self.redetect_after_decision_every)
        p.lost_backoff_after = 1  # from the first failure: no run of full-rate re-detections after it
        self.decision_time_s = round(now, 4)
        h = "?" if d.height_m is None else f"{d.height_m:.0f}"
        if d.action is Action.ABORT:
            self.statustext(f"vision ABORT {h}m: {d.reasons[0]}"[:50], M.MAV_SEVERITY_WARNING)
            self.command = CommandState(M.MAV_CMD_DO_GO_AROUND, "DO_GO_AROUND", (0.0,))
        else:
            self.statustext(f"vision LAND {h}m conf {d.mean_confidence:.2f}"[:50], M.MAV_SEVERITY_NOTICE)
            self.command = CommandState(M.MAV_CMD_NAV_LAND, "NAV_LAND", (0.0, 0.0, 0.0, math.nan, math.nan,
                                                                           math.nan, math.nan))
        self._send_command(now)

    def summary(self) -> dict[str, object]:
        """The decision, the command's fate and the counters, JSON-ready."""
        d = self.decision
        found = sum(det.found for det in self.detections)
        return {
            "decision": None if d is None else {
                "action": d.action.value, "reasons": list(d.reasons), "height_m": d.height_m,
                "found_fraction": d.found_fraction, "mean_confidence": d.mean_confidence,
                "lateral_offset_m": d.lateral_offset_m, "heading_error_deg": d.heading_error_deg,
                "time_s": self.decision_time_s},
            "command": None if self.command is None else self.command.as_dict(),
            "detections": len(self.detections), "found": found,
            "counters": dict(self.counters.__dict__),
        }


def _clamp_deg(v: float) -> float:
    return max(-180.0, min(180.0, v)) if math.isfinite(v) else 0.0
