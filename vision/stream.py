"""Receive the camera's video stream on the companion computer: RTP or MPEG-TS H.264 over UDP, or a file.

The onboard pipeline reads frames like this::

    with VideoReceiver("camera.sdp", timeout_s=0.5) as rx:
        for item in rx:
            if item is None:          # nothing arrived for timeout_s: coast on the last estimate
                continue
            frame_rgb, pts_s = item   # uint8 (H, W, 3) RGB, and its time in seconds

A reader thread demuxes and decodes with PyAV and hands frames over through a small queue, so the
caller never blocks longer than ``timeout_s`` when the stream stalls (OpenCV's reader would block for
30 s). On a live source the queue keeps the newest frames and drops the oldest: the vision pipeline
wants the present, not a backlog.

Frame times. The simulator stamps every frame with its simulated time and sequence number in an
H.264 SEI message (user data unregistered, :data:`SIM_TIME_SEI_UUID`); when it is present ``pts_s``
is that simulated time exactly, whatever the transport did to the timestamps. Otherwise (a real
camera, a recorded video) ``pts_s`` is the stream's own presentation time. This module defines the
stamp because it is the receiving side; the sender (``sitl/bridges/video.py``) imports it from here.

This module stands alone: it imports nothing from sitl/, scenes/ or autopilot_stub/.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import statistics
import struct
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import av
import numpy as np

__all__ = [
    "SIM_TIME_SEI_UUID",
    "ReceivedFrame",
    "ReceiverStats",
    "StreamEnded",
    "StreamError",
    "StreamOpenError",
    "VideoReceiver",
    "pack_sim_time",
    "unpack_sim_time",
]

# Identifies our SEI "user data unregistered" payload: 16 bytes of UUID, then the simulated time
# (float64, seconds) and the frame's sequence number (uint32), big-endian.
SIM_TIME_SEI_UUID = uuid.UUID("5c1f6d2e-9a4b-4c8e-b7a1-0d3e2f4a5b6c").bytes
_STAMP = struct.Struct(">dI")
_SEI_UNREGISTERED = av.sidedata.sidedata.Type.SEI_UNREGISTERED

# Low-latency input (shared/specs/video.md): low-delay decoding, and permission to follow an SDP
# file into udp/rtp. Live sources also skip stream probing: the SDP (rtpmap) or the MPEG-TS PMT
# already says H.264, and the decoder learns the size from the in-band SPS. With probing cut to one
# packet, ``fflags=nobuffer`` (the spec's choice) has nothing left to save and only harms: it discards
# the packets the probe read, and when that was a keyframe (a receiver reopening as the stream
# resumes) a whole GOP is lost. Measured: an MPEG-TS reopen lost 30 frames with it, none without.
_INPUT_OPTIONS = {"protocol_whitelist": "file,udp,rtp", "flags": "low_delay"}
_LIVE_OPTIONS = {
    "probesize": "32",
    "analyzeduration": "0",
    # A 720p keyframe is a burst of ~100 datagrams; a larger socket buffer keeps them all.
    "buffer_size": str(2 * 1024 * 1024),
    "overrun_nonfatal": "1",
}
_END = object()  # queue sentinel: a file source ended


class StreamError(Exception):
    """Something went wrong with the video stream; the message names the source."""


class StreamOpenError(StreamError):
    """The source could not be opened: missing SDP file, bad URL, or no stream within the open timeout."""


class StreamEnded(StreamError):
    """A file source has no more frames (live sources never end; they stall)."""


class ReceivedFrame(NamedTuple):
    """One decoded frame: ``frame_rgb`` uint8 (H, W, 3) RGB, ``pts_s`` its time in seconds."""

    frame_rgb: np.ndarray
    pts_s: float


@dataclass
class ReceiverStats:
    """Counters of a receiver, for logs and tests."""

    frames: int = 0  # frames decoded
    delivered: int = 0  # frames handed to the caller
    dropped: int = 0  # decoded frames dropped because the caller was slower than the stream
    lost: int = 0  # frames the sender stamped but we never decoded (gaps in the sequence numbers)
    stalls: int = 0  # reads that returned None because nothing arrived within the timeout
    decode_errors: int = 0  # packets the decoder rejected (loss, partial access units)
    reopens: int = 0  # times the reader reopened the source after it died


def pack_sim_time(sim_time_s: float, sequence: int) -> bytes:
    """SEI user-data payload carrying a frame's simulated time and sequence number."""
    return SIM_TIME_SEI_UUID + _STAMP.pack(float(sim_time_s), sequence & 0xFFFFFFFF)


def unpack_sim_time(payload: bytes) -> tuple[float, int] | None:
    """``(sim_time_s, sequence)`` from an SEI user-data payload, or None if it is not our stamp."""
    if len(payload) < 16 + _STAMP.size or payload[:16] != SIM_TIME_SEI_UUID:
        return None
    t, seq = _STAMP.unpack_from(payload, 16)
    return t, seq


def _frame_stamp(frame: av.VideoFrame) -> tuple[float, int] | None:
    """Our stamp among the frame's side data (the h264 decoder exports SEI user data there)."""
    # Index positionally: the mapping view keeps one entry per type, and x264's own version
    # string is SEI user data too (in the first keyframe).
    for sd in frame.side_data[:]:
        if sd.type == _SEI_UNREGISTERED:
            stamp = unpack_sim_time(bytes(sd))
            if stamp is not None:
                return stamp
    return None


def _is_file_source(source: str) -> bool:
    """A recorded video (decoded at its own pace, never dropped) rather than a live stream."""
    return "://" not in source and not source.lower().endswith(".sdp")


class VideoReceiver:
    """Decode a video stream in a reader thread; read frames with a timeout.

    Args:
        source: an SDP file (RTP), a ``udp://host:port`` URL (MPEG-TS), an ``rtp://`` URL, or a
            video file. Loopback or the camera link only; the receiver binds the port it names.
        timeout_s: how long :meth:`read` (and each step of iteration) waits for a frame before it
            reports a stall as None.
        open_timeout_s: how long until the first frame decodes before :class:`StreamOpenError`. A
            live stream can only be joined at a keyframe (the rest of the GOP in flight is lost),
            so allow more than one keyframe interval.
        max_queue: frames held for a slow caller; on a live source the oldest are dropped.

    Raises:
        StreamOpenError: at once for a missing SDP or video file; from :meth:`read` when the
            source cannot be opened, naming it.
    """

    def __init__(
        self, source: str | os.PathLike[str], timeout_s: float = 1.0, open_timeout_s: float = 10.0, max_queue: int = 2
    ) -> None:
        if timeout_s <= 0 or open_timeout_s <= 0 or max_queue < 1:
            raise ValueError(
                f"timeout_s and open_timeout_s must be > 0 and max_queue >= 1, "
                f"got {timeout_s}, {open_timeout_s}, {max_queue}"
            )
        self.source = os.fspath(source)
        self.timeout_s = float(timeout_s)
        self.open_timeout_s = float(open_timeout_s)
        self.live = not _is_file_source(self.source)
        if "://" not in self.source and not Path(self.source).is_file():
            kind = "SDP file" if self.source.lower().endswith(".sdp") else "video file"
            raise StreamOpenError(f"{self.source}: {kind} not found")
        self.stats = ReceiverStats()
        self.codec_name: str | None = None  # e.g. "h264", once opened
        self.width: int | None = None
        self.height: int | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self._error: BaseException | None = None
        self._ended = False
        self._closing = threading.Event()
        self._opened = threading.Event()
        self._last_seq: int | None = None
        self._synced = False
        self._open_deadline = time.monotonic() + self.open_timeout_s
        # The thread's read timeout bounds how long close() waits and how soon a dead source is
        # reopened; the caller's stall reports come from the queue timeout, not from it.
        self._read_timeout_s = min(max(self.timeout_s, 0.2), 1.0)
        self._thread = threading.Thread(target=self._run, name=f"VideoReceiver({self.source})", daemon=True)
        self._thread.start()

    # -- caller side ------------------------------------------------------------------------------

    def read(self, timeout_s: float | None = None) -> ReceivedFrame | None:
        """The next frame, or None if none arrived within ``timeout_s`` (default: the receiver's).

        Raises:
            StreamOpenError: the source could not be opened.
            StreamEnded: a file source has no more frames, or the receiver was closed.
        """
        if self._closing.is_set():
            raise StreamEnded(f"{self.source}: receiver closed")
        if self._ended:
            raise self._error or StreamEnded(f"{self.source}: end of stream")
        wait = self.timeout_s if timeout_s is None else timeout_s
        try:
            item = self._queue.get(timeout=wait)
        except queue.Empty:
            if self._error is not None:
                raise self._error from None
            self.stats.stalls += 1
            return None
        if item is _END:
            self._ended = True
            if self._error is not None:
                raise self._error
            raise StreamEnded(f"{self.source}: end of stream")
        self.stats.delivered += 1
        return item

    def __iter__(self) -> Iterator[ReceivedFrame | None]:
        """Frames as they come, None for each ``timeout_s`` without one; ends when closed or at a file's end."""
        while not self._closing.is_set():
            try:
                yield self.read()
            except StreamEnded:
                return

    def wait_open(self, timeout_s: float | None = None) -> None:
        """Block until the stream is open (codec and size known).

        Raises:
            StreamOpenError: it could not be opened, or not within ``timeout_s`` (default: open_timeout_s).
        """
        wait = self.open_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + wait
        while not self._opened.wait(0.05):
            if self._error is not None:
                raise self._error
            if time.monotonic() > deadline:
                raise StreamOpenError(f"{self.source}: no video stream within {wait:g} s")

    def close(self) -> None:
        """Stop the reader thread (returns within about one read timeout)."""
        self._closing.set()
        # Unblock a reader waiting to put into a full queue (file sources apply backpressure).
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        self._thread.join(timeout=2 * self._read_timeout_s + 1.0)

    def __enter__(self) -> VideoReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reader thread ----------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._read_loop()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, who re-raises it
            self._error = exc if isinstance(exc, StreamError) else StreamError(f"{self.source}: {exc}")
            self._put(_END, force=True)

    def _open(self, attempt_s: float) -> av.container.InputContainer | None:
        """One attempt to open the source; None if no video stream showed up in time."""
        options = dict(_INPUT_OPTIONS, **(_LIVE_OPTIONS if self.live else {}))
        # A bare udp:// URL carries MPEG-TS; naming the format spares probing the bytes.
        fmt = "mpegts" if self.source.startswith("udp://") else None
        try:
            container = av.open(self.source, format=fmt, options=options, timeout=(attempt_s, self._read_timeout_s))
        except av.error.ExitError:  # interrupted by the open timeout
            return None
        except (av.error.FFmpegError, OSError) as exc:
            raise StreamOpenError(f"{self.source}: cannot open: {exc}") from exc
        if not container.streams.video:
            container.close()
            if not self.live:
                raise StreamOpenError(f"{self.source}: no video stream")
            return None  # MPEG-TS: no PMT yet
        return container

    def _read_loop(self) -> None:
        opened_once = False
        while not self._closing.is_set():
            self._check_open_deadline()
            remaining = self._open_deadline - time.monotonic()
            # Short attempts, so close() is honoured soon: with probing cut to one packet, an open
            # only waits for that packet.
            attempt_s = self._read_timeout_s if self._opened.is_set() else min(self._read_timeout_s, remaining)
            container = self._open(attempt_s)
            if container is None:
                continue
            if opened_once:
                self.stats.reopens += 1
            opened_once = True
            try:
                ended = self._demux(container)
            finally:
                container.close()
            if ended:
                self._put(_END)  # behind the last frames: a file's end must not push them out
                return

    def _demux(self, container: av.container.InputContainer) -> bool:
        """Decode until the source ends (True) or dies (False, to reopen it) or we close."""
        stream = container.streams.video[0]
        cc = stream.codec_context
        cc.thread_type = "SLICE"  # frame threading would hold frames back, one per thread
        self.codec_name = cc.name
        self._synced = False  # until the first keyframe decodes, rejected packets are expected
        last_error_s = -1.0
        while not self._closing.is_set():
            try:
                for packet in container.demux(stream):
                    if self._closing.is_set():
                        return False
                    self._decode(stream, packet)
                    self._check_open_deadline()
                    last_error_s = -1.0
                if not self.live:
                    return True  # demux ended with an empty packet, which flushed the decoder
                return False  # a live source hit EOF: reopen it
            except av.error.ExitError:
                self._check_open_deadline()
                # The read timeout: the stream stalled. RTP can go on reading from the same
                # socket; an MPEG-TS reader stays failed, which shows as an immediate second error.
                now = time.monotonic()
                if last_error_s >= 0 and now - last_error_s < 0.5 * self._read_timeout_s:
                    return False
                last_error_s = now
        return False

    def _check_open_deadline(self) -> None:
        if not self._opened.is_set() and time.monotonic() > self._open_deadline:
            raise StreamOpenError(f"{self.source}: no decodable video within {self.open_timeout_s:g} s")

    def _decode(self, stream: av.video.stream.VideoStream, packet: av.Packet | None) -> None:
        try:
            frames = stream.decode(packet)
        except av.error.InvalidDataError:
            # P-frames before the first keyframe, a lost datagram, or a lone delimiter NAL at a
            # stall: skip it; the next keyframe repairs the picture.
            if self._synced:
                self.stats.decode_errors += 1
            return
        for frame in frames:
            if not self._synced:
                self._synced = True
                self.width, self.height = frame.width, frame.height
                self._opened.set()
            stamp = _frame_stamp(frame)
            if stamp is not None:
                pts_s, seq = stamp
                if self._last_seq is not None and seq > self._last_seq + 1:
                    self.stats.lost += seq - self._last_seq - 1
                self._last_seq = seq
            else:
                pts_s = float(frame.time) if frame.time is not None else float("nan")
            self.stats.frames += 1
            self._put(ReceivedFrame(frame.to_ndarray(format="rgb24"), pts_s))

    def _put(self, item: object, force: bool = False) -> None:
        """Queue an item: a live source drops the oldest when full, a file waits for the caller."""
        while not self._closing.is_set() or force:
            try:
                if self.live or force:
                    self._queue.put_nowait(item)
                else:
                    self._queue.put(item, timeout=self._read_timeout_s)
                return
            except queue.Full:
                if self.live or force:
                    try:
                        self._queue.get_nowait()
                        if item is not _END:
                            self.stats.dropped += 1
                    except queue.Empty:
                        pass


def main(argv: list[str] | None = None) -> int:
    """``python -m vision.stream SOURCE``: receive for a while and print what arrived, as JSON.

    With ``--frames-log`` each frame's (pts_s, monotonic receive time) is printed too, which the
    video benchmark uses to measure latency in a separate process, as on a companion computer.
    """
    ap = argparse.ArgumentParser(prog="python -m vision.stream", description=main.__doc__)
    ap.add_argument("source", help="SDP file, udp://host:port, or video file")
    ap.add_argument("--seconds", type=float, default=10.0, help="how long to receive")
    ap.add_argument("--timeout", type=float, default=1.0, help="stall timeout, s")
    ap.add_argument("--frames-log", action="store_true", help="list every frame's pts and receive time")
    args = ap.parse_args(argv)
    log: list[tuple[float, float]] = []
    stalls_at: list[float] = []
    t_end = time.monotonic() + args.seconds
    with VideoReceiver(args.source, timeout_s=args.timeout) as rx:
        while time.monotonic() < t_end:
            try:
                item = rx.read()
            except StreamEnded:
                break
            now = time.monotonic()
            if item is None:
                stalls_at.append(now)
            else:
                log.append((item.pts_s, now))
        report: dict[str, object] = {
            "source": rx.source,
            "codec": rx.codec_name,
            "width": rx.width,
            "height": rx.height,
            "stats": rx.stats.__dict__,
        }
    if len(log) > 1:
        report["fps_received"] = (len(log) - 1) / (log[-1][1] - log[0][1])
        report["pts_step_median_s"] = statistics.median(b[0] - a[0] for a, b in zip(log, log[1:], strict=False))
    if args.frames_log:
        report["frames"] = log
    json.dump(report, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
