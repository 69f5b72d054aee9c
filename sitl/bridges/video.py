"""Camera frames out of the simulator: an MP4 file, or a live H.264 stream over UDP (RTP or MPEG-TS).

- :class:`Mp4Writer` writes a browser-playable MP4 (libx264, yuv420p, ``+faststart``) whose
  presentation times are the frames' simulated times, atomically (temp name, renamed on close).
- :class:`VideoServer` sends the live stream the onboard process reads with
  :class:`vision.stream.VideoReceiver`: RTP H.264 to UDP 5600 (the ground-station convention) with an
  SDP file for players, or MPEG-TS over UDP (5601).
- :func:`video_stream_information` gives the MAVLink VIDEO_STREAM_INFORMATION fields of a stream.

Three things make the live stream low-latency and faithful to simulated time (measured on this
machine; see tests/sitl/test_video.py and ``python -m bench video``):

1. libx264 with ``preset=ultrafast, tune=zerolatency`` and a keyframe every second, so SPS/PPS recur
   in-band and a receiver can join mid-stream. The options are given once, when the stream is
   created: reassigning the codec context's options later silently drops them (shared/specs/video.md).
2. Each access unit is followed by an access unit delimiter NAL. FFmpeg's H.264 parser only knows a
   frame is complete when the next one starts, so without it every frame waits one frame period
   (33 ms at 30 fps) in the receiver; with it the frame is decoded as soon as it arrives. For
   MPEG-TS the video PES length is written too (``omit_video_pes_length=0``), or the demuxer would
   hold each frame until the next PES header (another frame period); frames over 64 KB cannot carry a
   length, so only those keep that wait.
3. Each frame carries its simulated time and a sequence number in an SEI message (the stamp defined
   by vision/stream.py, the receiving side), so the receiver gets the exact sim time back whatever
   the transport does to timestamps (RTP's random base, MPEG-TS's mux delay), and can count losses.

Determinism of the MP4: identical frames give a byte-identical file (tests/sitl/test_video.py
writes one three times), with libx264's default frame threads. On this machine that needed
libx264's AVX-512 code masked out (see :func:`_deterministic_x264_options`): with it the same YUV
input gave a different file in up to four pytest runs in five here.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from fractions import Fraction
from pathlib import Path
from types import TracebackType

import av
import numpy as np
from av.video.reformatter import VideoReformatter

from vision.stream import pack_sim_time

__all__ = [
    "RTP_PORT",
    "MPEGTS_PORT",
    "TIME_BASE",
    "Mp4Writer",
    "VideoServer",
    "live_encoder_options",
    "sdp_text",
    "video_stream_information",
]

RTP_PORT = 5600  # ground-station convention (QGroundControl listens here); RTCP uses port + 1
MPEGTS_PORT = 5601
TIME_BASE = Fraction(1, 90_000)  # the 90 kHz clock of RTP and MPEG-TS; fine enough for the MP4 too

# MAVLink VIDEO_STREAM_TYPE and VIDEO_STREAM_ENCODING values (common.xml).
_MAVLINK_STREAM_TYPE = {"rtp": 1, "mpegts": 3}  # RTPUDP, MPEG_TS
_MAVLINK_ENCODING_H264 = 1
_MAVLINK_FLAG_RUNNING = 1

_AUD_NAL = b"\x00\x00\x00\x01\x09\xf0"  # access unit delimiter, primary_pic_type 7 (any slice type)
_RTP_PAYLOAD_TYPE = 96
# FFmpeg's AVColorSpace / AVColorRange values for the BT.601 matrix and limited range we convert with.
_AVCOL_SPC_SMPTE170M = 6
_AVCOL_RANGE_MPEG = 1


def live_encoder_options(fps: float, crf: int = 23) -> dict[str, str]:
    """libx264 options of the live stream: fastest preset, no frame delay, a keyframe each second."""
    return {
        "preset": "ultrafast",
        "tune": "zerolatency",  # no B-frames, no lookahead: one packet out per frame in
        "g": str(max(1, round(fps))),
        "crf": str(crf),
    }


def _check_size(width: int, height: int) -> None:
    if width <= 0 or height <= 0 or width % 2 or height % 2:
        raise ValueError(f"width and height must be positive and even (yuv420p), got {width}x{height}")


def _check_frame(frame_rgb: np.ndarray, width: int, height: int) -> np.ndarray:
    """The frame as a C-contiguous uint8 (H, W, 3) array, or ValueError naming what it got."""
    if not isinstance(frame_rgb, np.ndarray) or frame_rgb.dtype != np.uint8 or frame_rgb.shape != (height, width, 3):
        got = (
            f"{frame_rgb.dtype} {frame_rgb.shape}" if isinstance(frame_rgb, np.ndarray) else type(frame_rgb).__name__
        )
        raise ValueError(f"frame must be uint8 RGB of shape ({height}, {width}, 3), got {got}")
    return np.ascontiguousarray(frame_rgb)


class _Yuv420:
    """RGB ndarray -> yuv420p VideoFrame, BT.601 limited range, tagged so players invert it right."""

    def __init__(self) -> None:
        self._reformatter = VideoReformatter()

    def __call__(self, frame_rgb: np.ndarray, pts: int) -> av.VideoFrame:
        src = av.VideoFrame.from_ndarray(frame_rgb, format="rgb24")
        # threads=1: a deterministic conversion, cheap next to the encoder at our sizes.
        out = self._reformatter.reformat(
            src, format="yuv420p", src_colorspace="ITU601", dst_colorspace="ITU601", dst_color_range="MPEG", threads=1
        )
        out.pts = pts
        out.time_base = TIME_BASE
        return out


def _deterministic_x264_options() -> dict[str, str]:
    """Options that make libx264 byte-reproducible on this machine's CPU.

    libx264's AVX-512 code gives output that varies between runs of the same input (measured here:
    the first file written in a process often differed from the next ones, with identical YUV
    input, x264 threads or not). With AVX-512 masked out it is reproducible. Only CPUs with
    AVX-512 need this, and all of those have the instruction sets listed.
    """
    try:
        flags = Path("/proc/cpuinfo").read_text().split()
    except OSError:
        return {}
    if "avx512bw" not in flags:
        return {}
    return {"x264-params": "asm=MMX2,SSE,SSE2,SSE3,SSSE3,SSE4.1,SSE4.2,AVX,FMA3,BMI1,BMI2,AVX2,LZCNT,Cache64"}


def _add_h264_stream(
    container: av.container.OutputContainer, width: int, height: int, fps: float, options: dict[str, str]
) -> av.video.stream.VideoStream:
    """An H.264 stream in ``container``; its options are set here, once (see the module docstring)."""
    stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001), options=options)
    stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
    stream.time_base = TIME_BASE
    cc = stream.codec_context
    cc.time_base = TIME_BASE
    cc.colorspace, cc.color_range = _AVCOL_SPC_SMPTE170M, _AVCOL_RANGE_MPEG
    return stream


def _to_pts(time_s: float, last_pts: int | None) -> int:
    """The 90 kHz pts of a sim time; ValueError unless later than the last frame's."""
    pts = round(float(time_s) / TIME_BASE)
    if last_pts is not None and pts <= last_pts:
        raise ValueError(
            f"frame times must increase (by more than 1/90000 s): got {time_s!r} s "
            f"after {float(last_pts * TIME_BASE)!r} s"
        )
    return pts


class Mp4Writer:
    """Write RGB frames at their simulated times into a browser-playable H.264 MP4.

    The file appears at ``path`` only when :meth:`close` succeeds; until then it is written to a
    hidden temporary name beside it, which :meth:`abort` (or an exception in a ``with`` block) removes.

    Args:
        path: the final ``.mp4`` path.
        width, height: frame size in pixels (even).
        fps: nominal frame rate (for players and the encoder's rate control; the times come from
            :meth:`write`).
        crf: libx264 quality (lower is better; 18-23 is visually good).
        preset: libx264 preset.
        start_s: the sim time shown as 0 in players; None takes the first frame's time (a file that
            starts with an offset makes some browsers show a blank lead). It is stored in the file's
            ``comment`` metadata as ``sim_start_s=...``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        width: int,
        height: int,
        fps: float,
        crf: int = 20,
        preset: str = "veryfast",
        start_s: float | None = None,
    ) -> None:
        _check_size(width, height)
        if fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.path = Path(path)
        self.width, self.height, self.fps = width, height, float(fps)
        self.start_s = start_s
        self.frames_written = 0
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self._container = av.open(str(self._tmp), "w", format="mp4", options={"movflags": "+faststart"})
        self._stream = _add_h264_stream(
            self._container, width, height, fps, {"preset": preset, "crf": str(crf), **_deterministic_x264_options()}
        )
        self._yuv = _Yuv420()
        self._last_pts: int | None = None
        self._done = False

    def write(self, frame_rgb: np.ndarray, time_s: float) -> None:
        """Append one frame (uint8 (H, W, 3) RGB) shown at sim time ``time_s`` (seconds, increasing)."""
        if self._done:
            raise ValueError(f"{self.path}: writer is closed")
        frame_rgb = _check_frame(frame_rgb, self.width, self.height)
        if self.frames_written == 0:
            if self.start_s is None:
                self.start_s = float(time_s)
            # Before the first packet, while the header is still unwritten.
            self._container.metadata["comment"] = f"sim_start_s={self.start_s!r}"
        pts = _to_pts(float(time_s) - self.start_s, self._last_pts)
        if pts < 0:
            raise ValueError(f"frame time {time_s!r} s is before start_s {self.start_s!r} s")
        self._last_pts = pts
        for packet in self._stream.encode(self._yuv(frame_rgb, pts)):
            self._container.mux(packet)
        self.frames_written += 1

    def close(self) -> Path:
        """Flush the encoder, finish the file (moov moved to the front) and rename it into place."""
        if self._done:
            return self.path
        self._done = True
        try:
            if self.frames_written == 0:
                raise ValueError(f"{self.path}: no frames written")
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except BaseException:
            self._discard()
            raise
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the file being written; nothing appears at ``path``."""
        if not self._done:
            self._done = True
            self._discard()

    def _discard(self) -> None:
        try:
            self._container.close()
        except (av.error.FFmpegError, OSError, ValueError):
            pass  # a half-written file is being thrown away anyway
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def sdp_text(host: str, port: int, fps: float | None = None) -> str:
    """The SDP a player (or :class:`vision.stream.VideoReceiver`) opens to receive our RTP H.264 stream."""
    lines = [
        "v=0",
        f"o=- 0 0 IN IP4 {host}",
        "s=runway-sitl camera",
        f"c=IN IP4 {host}",
        "t=0 0",
        f"m=video {port} RTP/AVP {_RTP_PAYLOAD_TYPE}",
        f"a=rtpmap:{_RTP_PAYLOAD_TYPE} H264/90000",
        f"a=fmtp:{_RTP_PAYLOAD_TYPE} packetization-mode=1",
    ]
    if fps:
        lines.append(f"a=framerate:{fps:g}")
    return "\n".join(lines) + "\n"


def _escape_rbsp(body: bytes) -> bytes:
    """Insert emulation-prevention bytes so no 00 00 0x (x <= 3) appears inside a NAL unit."""
    out = bytearray()
    zeros = 0
    for b in body:
        if zeros >= 2 and b <= 3:
            out.append(3)
            zeros = 0
        out.append(b)
        zeros = zeros + 1 if b == 0 else 0
    return bytes(out)


def _sei_nal(payload: bytes) -> bytes:
    """An Annex B SEI NAL unit holding one user_data_unregistered message (payload type 5)."""
    size = len(payload)
    header = bytearray([5])
    while size >= 255:
        header.append(255)
        size -= 255
    header.append(size)
    return b"\x00\x00\x00\x01\x06" + _escape_rbsp(bytes(header) + payload + b"\x80")


def _stamp_access_unit(data: bytes, sei: bytes) -> bytes:
    """The access unit with ``sei`` before its first slice (after SPS/PPS) and a delimiter after it."""
    i = 0
    while True:
        j = data.find(b"\x00\x00\x01", i)
        if j < 0 or j + 3 >= len(data):
            return sei + data + _AUD_NAL  # no slice found: keep the stream valid anyway
        if data[j + 3] & 0x1F in (1, 5):  # coded slice (non-IDR, IDR)
            start = j - 1 if j > 0 and data[j - 1] == 0 else j  # include a 4-byte start code
            return data[:start] + sei + data[start:] + _AUD_NAL
        i = j + 3


class VideoServer:
    """Encode frames and send them as a live H.264 stream over UDP, with simulated-time stamps.

    Args:
        kind: ``"rtp"`` (RTP H.264, an SDP file for the receiver) or ``"mpegts"`` (MPEG-TS in
            1316-byte datagrams, seven TS packets each).
        host: where the receiver listens; loopback by default.
        port: UDP port; None for the convention: 5600 for RTP (RTCP then uses 5601), 5601 for MPEG-TS.
            Do not run both kinds at their default ports at once.
        width, height: frame size (even).
        fps: nominal frame rate; the keyframe interval is one second of frames.
        sdp_path: for RTP, where to write the SDP file (atomically, before the first frame).
        crf: libx264 quality.
        background: encode and send in a worker thread. ``send`` then only queues the frame (up to
            ``queue_frames`` of them; a full queue blocks the caller, frames are never dropped),
            so the colour conversion and libx264, which release the GIL, run while the simulator
            renders the next frame. An error in the worker is raised by the next ``send`` or by
            ``close``. The stream's bytes do not depend on it.

    ``send(frame, time_s)`` encodes and sends (or queues); the caller paces it (live mode runs the
    sim clock against the wall clock). Close with :meth:`close` or use it as a context manager.
    """

    def __init__(
        self,
        kind: str = "rtp",
        host: str = "127.0.0.1",
        port: int | None = None,
        width: int = 640,
        height: int = 480,
        fps: float = 30.0,
        sdp_path: str | os.PathLike[str] | None = None,
        crf: int = 23,
        background: bool = False,
        queue_frames: int = 4,
    ) -> None:
        if kind not in _MAVLINK_STREAM_TYPE:
            raise ValueError(f"kind must be 'rtp' or 'mpegts', got {kind!r}")
        if queue_frames < 1:
            raise ValueError(f"queue_frames must be >= 1, got {queue_frames}")
        _check_size(width, height)
        if fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.kind = kind
        self.host = host
        self.port = int(port if port is not None else (RTP_PORT if kind == "rtp" else MPEGTS_PORT))
        self.width, self.height, self.fps = width, height, float(fps)
        self.sdp_path = Path(sdp_path) if sdp_path is not None else None
        self.frames_sent = 0
        self.bytes_sent = 0
        self.encode_ms: list[float] = []  # wall time of each frame's conversion, encoding and sending
        if kind == "rtp":
            self.url = f"rtp://{host}:{self.port}"
            self.sdp = sdp_text(host, self.port, fps)
            if self.sdp_path is not None:
                tmp = self.sdp_path.with_name(f".{self.sdp_path.name}.{os.getpid()}.tmp")
                tmp.write_text(self.sdp)
                os.replace(tmp, self.sdp_path)  # a receiver never reads half a file
            self._container = av.open(self.url, "w", format="rtp")
        else:
            self.url = f"udp://{host}:{self.port}?pkt_size=1316"
            self.sdp = ""
            # flush_packets: send a frame's last, partly filled datagram now, not with the next frame.
            self._container = av.open(
                self.url, "w", format="mpegts", options={"omit_video_pes_length": "0", "flush_packets": "1"}
            )
        self._stream = _add_h264_stream(self._container, width, height, fps, live_encoder_options(fps, crf))
        self._yuv = _Yuv420()
        self._last_pts: int | None = None
        self._stamps: dict[int, bytes] = {}  # pts -> SEI of frames inside the encoder
        self._closed = False
        self._error: BaseException | None = None
        self._jobs: queue.Queue | None = None
        self._worker: threading.Thread | None = None
        if background:
            self._jobs = queue.Queue(maxsize=queue_frames)
            self._worker = threading.Thread(target=self._work, name=f"VideoServer({self.url})", daemon=True)
            self._worker.start()

    @property
    def receiver_source(self) -> str:
        """What :class:`vision.stream.VideoReceiver` opens: the SDP file (RTP) or the UDP URL (MPEG-TS)."""
        if self.kind == "rtp":
            if self.sdp_path is None:
                raise ValueError("an RTP receiver needs the SDP file: pass sdp_path")
            return str(self.sdp_path)
        return f"udp://{self.host}:{self.port}"

    def send(self, frame_rgb: np.ndarray, time_s: float) -> None:
        """Encode one uint8 (H, W, 3) RGB frame rendered at sim time ``time_s`` (s, increasing) and send it."""
        if self._closed:
            raise ValueError(f"{self.url}: server is closed")
        self._raise_worker_error()
        frame_rgb = _check_frame(frame_rgb, self.width, self.height)
        pts = _to_pts(time_s, self._last_pts)
        self._last_pts = pts
        sei = _sei_nal(pack_sim_time(float(time_s), self.frames_sent))
        self.frames_sent += 1
        if self._jobs is None:
            self._encode(frame_rgb, pts, sei)
        else:
            # the caller hands the array over: it must not write into it afterwards
            self._jobs.put((frame_rgb, pts, sei))

    def _encode(self, frame_rgb: np.ndarray, pts: int, sei: bytes) -> None:
        t0 = time.perf_counter()
        self._stamps[pts] = sei
        self._mux(self._stream.encode(self._yuv(frame_rgb, pts)))
        self.encode_ms.append((time.perf_counter() - t0) * 1000.0)

    def _work(self) -> None:
        assert self._jobs is not None
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is None:  # after an error, drain the queue so the caller never blocks
                try:
                    self._encode(*job)
                except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                    self._error = exc

    def _raise_worker_error(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"{self.url}: the encoder thread failed: {self._error}") from self._error

    def _mux(self, packets: list[av.Packet]) -> None:
        for p in packets:
            sei = self._stamps.pop(p.pts, b"")
            out = av.Packet(_stamp_access_unit(bytes(p), sei))
            out.pts, out.dts, out.time_base = p.pts, p.dts, p.time_base
            out.is_keyframe = p.is_keyframe
            out.stream = self._stream
            self.bytes_sent += out.size
            self._container.mux(out)

    def stream_information(self, hfov_deg: float, bitrate_bps: int = 0) -> dict[str, object]:
        """The MAVLink VIDEO_STREAM_INFORMATION fields of this stream (see :func:`video_stream_information`)."""
        return video_stream_information(self.kind, self.port, self.width, self.height, self.fps, hfov_deg, bitrate_bps)

    def close(self) -> None:
        """Flush the encoder and close the socket (RTP sends an RTCP BYE)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._worker is not None:
                assert self._jobs is not None
                self._jobs.put(None)
                self._worker.join()
                self._raise_worker_error()
            self._mux(self._stream.encode(None))
        finally:
            self._container.close()

    def __enter__(self) -> VideoServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def video_stream_information(
    kind: str,
    port: int,
    width: int,
    height: int,
    fps: float,
    hfov_deg: float,
    bitrate_bps: int = 0,
    stream_id: int = 1,
    name: str = "camera",
) -> dict[str, object]:
    """The fields of MAVLink VIDEO_STREAM_INFORMATION for one of our streams, as a plain dict.

    ``type`` is VIDEO_STREAM_TYPE_RTPUDP (1) for RTP or VIDEO_STREAM_TYPE_MPEG_TS (3); for both, the
    MAVLink definition makes ``uri`` the UDP port the ground station should listen on. ``hfov`` is
    whole degrees. The keys are pymavlink's ``video_stream_information_send`` argument names.
    """
    if kind not in _MAVLINK_STREAM_TYPE:
        raise ValueError(f"kind must be 'rtp' or 'mpegts', got {kind!r}")
    return {
        "stream_id": stream_id,
        "count": 1,
        "type": _MAVLINK_STREAM_TYPE[kind],
        "flags": _MAVLINK_FLAG_RUNNING,
        "framerate": float(fps),
        "resolution_h": int(width),
        "resolution_v": int(height),
        "bitrate": int(bitrate_bps),
        "rotation": 0,
        "hfov": round(hfov_deg),
        "name": name,
        "uri": str(port),
        "encoding": _MAVLINK_ENCODING_H264,
    }
