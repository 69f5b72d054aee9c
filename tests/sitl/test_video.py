"""Tests of sitl.bridges.video: the MP4 writer, and the live RTP / MPEG-TS streams decoded on loopback.

The live tests run a real sender (libx264 through PyAV's rtp / mpegts muxers) paced at the frame
rate against the real receiver (vision.stream), on free loopback ports, for a few seconds each.
"""

from __future__ import annotations

import socket
import statistics
import threading
import time
from pathlib import Path

import av
import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl.bridges.video import (
    TIME_BASE,
    Mp4Writer,
    VideoServer,
    _escape_rbsp,
    _stamp_access_unit,
    sdp_text,
    video_stream_information,
)
from vision.stream import VideoReceiver, unpack_sim_time

W, H, FPS = 320, 240, 30


def smooth_frame(i: int, width: int = W, height: int = H) -> np.ndarray:
    """A smooth moving pattern: drifting gradients and a soft blob (what H.264 codes well)."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    cx = (0.2 + 0.6 * ((i * 0.013) % 1.0)) * width
    blob = np.exp(-((x - cx) ** 2 + (y - height / 2) ** 2) / (2 * (0.08 * width) ** 2))
    r = 128 + 100 * np.sin(2 * np.pi * (x / width + i / 90))
    g = 40 + 180 * y / height
    b = 30 + 200 * blob
    return np.clip(np.stack([r, g, b], axis=-1), 0, 255).astype(np.uint8)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def free_udp_port_pair() -> int:
    """An even loopback UDP port whose successor is free too (RTP uses port + 1 for RTCP)."""
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port % 2 or port > 65000:
            continue
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a, socket.socket(
                socket.AF_INET, socket.SOCK_DGRAM
            ) as b:
                a.bind(("127.0.0.1", port))
                b.bind(("127.0.0.1", port + 1))
        except OSError:
            continue
        return port
    raise RuntimeError("no free UDP port pair on 127.0.0.1")


def top_level_boxes(data: bytes) -> list[str]:
    """The ISO-BMFF top-level box types of an MP4, in file order."""
    boxes, pos = [], 0
    while pos + 8 <= len(data):
        size = int.from_bytes(data[pos : pos + 4], "big")
        kind = data[pos + 4 : pos + 8].decode("latin-1")
        if size == 1:  # 64-bit size follows
            size = int.from_bytes(data[pos + 8 : pos + 16], "big")
        elif size == 0:  # box runs to the end of the file
            size = len(data) - pos
        assert size >= 8, f"corrupt box {kind!r} at {pos}"
        boxes.append(kind)
        pos += size
    assert pos == len(data), "boxes do not tile the file"
    return boxes


# -- MP4 ------------------------------------------------------------------------------------------


def test_mp4_h264_yuv420p_sim_time_pts_and_faststart(tmp_path: Path) -> None:
    path = tmp_path / "approach.mp4"
    frames = [smooth_frame(i) for i in range(60)]
    times = [i / FPS for i in range(60)]
    with Mp4Writer(path, W, H, FPS) as w:
        for f, t in zip(frames, times, strict=True):
            w.write(f, t)
        assert not path.exists(), "the final name must appear only on close"
    assert path.is_file() and w.frames_written == 60
    assert sorted(p.name for p in tmp_path.iterdir()) == ["approach.mp4"], "temp file left behind"

    data = path.read_bytes()
    boxes = top_level_boxes(data)
    assert boxes[0] == "ftyp" and "moov" in boxes and "mdat" in boxes
    assert boxes.index("moov") < boxes.index("mdat"), f"not faststart: {boxes}"

    with av.open(str(path)) as c:
        s = c.streams.video[0]
        assert s.codec_context.name == "h264" and s.codec_context.pix_fmt == "yuv420p"
        assert (s.width, s.height) == (W, H)
        assert c.duration is not None and abs(c.duration / 1e6 - 2.0) < 0.05
        assert c.metadata.get("comment") == "sim_start_s=0.0"
        decoded = [(fr.time, fr.to_ndarray(format="rgb24")) for fr in c.decode(video=0)]
    assert len(decoded) == 60
    pts = [t for t, _ in decoded]
    np.testing.assert_allclose(pts, times, atol=float(TIME_BASE))
    worst = min(psnr(img, ref) for (_, img), ref in zip(decoded, frames, strict=True))
    assert worst > 30.0, f"decoded MP4 frames differ from the written ones: PSNR {worst:.1f} dB"


def test_mp4_starts_at_first_frame_time_and_records_the_offset(tmp_path: Path) -> None:
    path = tmp_path / "late.mp4"
    times = [12.5 + i / FPS for i in range(10)]
    with Mp4Writer(path, W, H, FPS) as w:
        for i, t in enumerate(times):
            w.write(smooth_frame(i), t)
    with av.open(str(path)) as c:
        assert c.metadata.get("comment") == "sim_start_s=12.5"
        pts = [fr.time for fr in c.decode(video=0)]
    np.testing.assert_allclose(pts, [t - 12.5 for t in times], atol=float(TIME_BASE))


def test_mp4_aborted_or_failed_write_leaves_no_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.mp4"
    with pytest.raises(RuntimeError, match="renderer crashed"):
        with Mp4Writer(path, W, H, FPS) as w:
            for i in range(10):
                w.write(smooth_frame(i), i / FPS)
            raise RuntimeError("renderer crashed")
    assert list(tmp_path.iterdir()) == []

    with pytest.raises(ValueError, match=r"\(240, 320, 3\).*\(240, 320\)"):
        with Mp4Writer(path, W, H, FPS) as w:
            w.write(smooth_frame(0), 0.0)
            w.write(smooth_frame(1)[..., 0], 1 / FPS)  # grey frame: wrong shape
    with pytest.raises(ValueError, match="must increase"):
        with Mp4Writer(path, W, H, FPS) as w:
            w.write(smooth_frame(0), 1.0)
            w.write(smooth_frame(1), 1.0)
    with pytest.raises(ValueError, match="no frames"):
        with Mp4Writer(path, W, H, FPS):
            pass
    assert list(tmp_path.iterdir()) == []


def test_mp4_is_deterministic(tmp_path: Path) -> None:
    frames = [smooth_frame(i) for i in range(30)]
    digests = []
    for name in ("a.mp4", "b.mp4", "c.mp4"):
        with Mp4Writer(tmp_path / name, W, H, FPS) as w:
            for i, f in enumerate(frames):
                w.write(f, i / FPS)
        digests.append((tmp_path / name).read_bytes())
    assert digests[0] == digests[1] == digests[2]


# -- live streams on loopback ---------------------------------------------------------------------


class _PacedSender(threading.Thread):
    """Send smooth frames at FPS against the wall clock; sim time runs at ``sim_rate`` x wall."""

    def __init__(self, server: VideoServer, n_frames: int, sim_t0: float, sim_rate: float) -> None:
        super().__init__(daemon=True)
        self.server, self.n, self.sim_t0, self.sim_rate = server, n_frames, sim_t0, sim_rate
        self.sent: dict[float, tuple[float, np.ndarray]] = {}  # sim time -> (send wall time, frame)
        self.error: BaseException | None = None
        self.t0 = time.perf_counter()

    def sim_time(self, i: int) -> float:
        return self.sim_t0 + self.sim_rate * i / FPS

    def run(self) -> None:
        try:
            for i in range(self.n):
                while time.perf_counter() - self.t0 < i / FPS:
                    time.sleep(0.0005)
                frame, t = smooth_frame(i), self.sim_time(i)
                self.sent[t] = (time.perf_counter(), frame)
                self.server.send(frame, t)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test
            self.error = exc


@pytest.mark.parametrize("kind,background", [("rtp", False), ("mpegts", False), ("rtp", True)])
def test_live_stream_loopback(kind: str, background: bool, tmp_path: Path, record_property) -> None:
    port = free_udp_port_pair()
    sdp = tmp_path / "camera.sdp"
    # Sim time runs at half the wall clock from t=100 s: the receiver must return sim time, not
    # wall time nor the transport's timestamps. background: the encoder's worker thread (live mode).
    with VideoServer(kind, port=port, width=W, height=H, fps=FPS, sdp_path=sdp, background=background) as server:
        if kind == "rtp":
            assert sdp.read_text() == server.sdp and f"m=video {port} RTP/AVP 96" in server.sdp
        sender = _PacedSender(server, n_frames=75, sim_t0=100.0, sim_rate=0.5)
        sender.start()
        time.sleep(0.3)  # join mid-stream: the first GOP is already gone
        received: list[tuple[float, float, np.ndarray]] = []  # (arrival wall time, pts_s, frame)
        with VideoReceiver(server.receiver_source, timeout_s=0.5, open_timeout_s=5.0) as rx:
            while True:
                item = rx.read()
                if item is None:
                    if not sender.is_alive():
                        break
                    continue
                received.append((time.perf_counter(), item.pts_s, item.frame_rgb))
            stats = rx.stats
            assert rx.codec_name == "h264" and (rx.width, rx.height) == (W, H)
        sender.join()
    assert sender.error is None, sender.error

    # Joined at a keyframe (SPS/PPS in-band, every FPS frames) and got everything after it.
    pts = [p for _, p, _ in received]
    index = [round((p - 100.0) / 0.5 * FPS) for p in pts]
    assert len(received) >= 40, f"only {len(received)} frames decoded"
    assert index[0] % FPS == 0 and index[0] >= 15, f"first decoded frame {index[0]} is not the next keyframe"
    # In order and each once; how many arrive over loopback UDP depends on the machine's speed
    # (loss and latency are benchmark figures: bench/bench_video.py), so they are recorded, not asserted.
    assert index == sorted(set(index)) and index[-1] <= 74, "frames out of order or repeated"
    record_property(f"{kind}_frames_lost", int(stats.lost) + int(stats.dropped))
    assert all(p in sender.sent for p in pts), "pts_s is not the sender's sim time"

    for _, _, img in received:
        assert img.dtype == np.uint8 and img.shape == (H, W, 3)
    quality = [psnr(img, sender.sent[p][1]) for _, p, img in received]
    latency_ms = [(t - sender.sent[p][0]) * 1e3 for t, p, _ in received]
    median_ms = statistics.median(latency_ms)
    record_property(f"{kind}_latency_median_ms", round(median_ms, 2))
    record_property(f"{kind}_psnr_min_db", round(min(quality), 1))
    print(
        f"\n{kind} {W}x{H}@{FPS}: {len(received)} frames, render->decode latency median {median_ms:.1f} ms, "
        f"max {max(latency_ms):.1f} ms, PSNR min {min(quality):.1f} dB"
    )
    assert min(quality) > 30.0


# -- pieces ---------------------------------------------------------------------------------------


def test_sim_time_stamp_sits_between_parameter_sets_and_slice() -> None:
    sps, pps = b"\x00\x00\x00\x01\x67\x42\x00\x1e", b"\x00\x00\x00\x01\x68\xce\x38\x80"
    idr = b"\x00\x00\x00\x01\x65\x88\x84\x00"
    au = _stamp_access_unit(sps + pps + idr, b"<SEI>")
    assert au == sps + pps + b"<SEI>" + idr + b"\x00\x00\x00\x01\x09\xf0"
    # No start code may appear inside a NAL: 00 00 0x gets an emulation-prevention 03.
    assert _escape_rbsp(b"\x00\x00\x01\x00\x00\x00\x05") == b"\x00\x00\x03\x01\x00\x00\x03\x00\x05"


def test_stream_packets_carry_the_stamp(tmp_path: Path) -> None:
    """Every access unit the server sends holds its sim time and sequence number in SEI user data."""
    # Capture the datagrams with a plain socket and decode them as a file.
    port = free_udp_port_pair()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", port))
        sink.settimeout(2.0)
        with VideoServer("mpegts", port=port, width=W, height=H, fps=FPS) as server:
            for i in range(5):
                server.send(smooth_frame(i), 7.0 + i / FPS)
        data = b""
        try:
            while True:
                datagram = sink.recv(65536)
                # At most 7 TS packets per datagram; a frame's last one is flushed part-filled.
                assert len(datagram) % 188 == 0 and 0 < len(datagram) <= 1316, len(datagram)
                data += datagram
        except TimeoutError:
            pass
    ts = tmp_path / "capture.ts"
    ts.write_bytes(data)
    stamps = []
    rejected = 0
    with av.open(str(ts)) as c:
        for packet in c.demux(video=0):
            try:
                decoded = packet.decode()
            except av.error.InvalidDataError:  # the lone delimiter NAL after the last frame
                rejected += 1
                continue
            for fr in decoded:
                for sd in fr.side_data[:]:
                    stamp = unpack_sim_time(bytes(sd))
                    if stamp is not None:
                        stamps.append(stamp)
    assert rejected <= 1
    assert stamps == [(7.0 + i / FPS, i) for i in range(5)]
    assert server.frames_sent == 5 and server.bytes_sent > 0


def test_sdp_text_is_what_players_need() -> None:
    text = sdp_text("127.0.0.1", 5600, 30)
    lines = text.splitlines()
    assert lines[0] == "v=0" and "c=IN IP4 127.0.0.1" in lines
    assert "m=video 5600 RTP/AVP 96" in lines and "a=rtpmap:96 H264/90000" in lines
    assert "a=fmtp:96 packetization-mode=1" in lines


@pytest.mark.parametrize(("kind", "mav_type", "port"), [("rtp", 1, 5600), ("mpegts", 3, 5601)])
def test_video_stream_information_packs_as_mavlink(kind: str, mav_type: int, port: int) -> None:
    info = video_stream_information(kind, port, 1280, 720, 30.0, hfov_deg=69.4)
    assert info["type"] == mav_type and info["uri"] == str(port) and info["hfov"] == 69
    assert (info["resolution_h"], info["resolution_v"], info["framerate"]) == (1280, 720, 30.0)
    assert info["encoding"] == mavlink.VIDEO_STREAM_ENCODING_H264
    mav = mavlink.MAVLink(None)
    fields = dict(info, name=str(info["name"]).encode(), uri=str(info["uri"]).encode())
    msg = mav.video_stream_information_encode(**fields)
    decoded = mav.decode(bytearray(msg.pack(mav)))
    assert decoded.type == mav_type and decoded.uri == str(port) and decoded.resolution_v == 720
    with pytest.raises(ValueError, match="kind"):
        video_stream_information("rtsp", 554, 640, 480, 30.0, 60.0)


def test_server_default_ports_and_bad_input() -> None:
    with VideoServer("mpegts") as ts, VideoServer("rtp") as rtp:  # opened, nothing sent
        assert (ts.port, rtp.port) == (5601, 5600) and ts.receiver_source == "udp://127.0.0.1:5601"
    with pytest.raises(ValueError, match="kind"):
        VideoServer("webrtc")
    with pytest.raises(ValueError, match="even"):
        VideoServer("rtp", width=321, height=240)
    port = free_udp_port_pair()
    with VideoServer("rtp", port=port, width=W, height=H, fps=FPS) as server:
        with pytest.raises(ValueError, match="uint8 RGB"):
            server.send(smooth_frame(0).astype(np.float32), 0.0)
        server.send(smooth_frame(0), 0.0)
        with pytest.raises(ValueError, match="must increase"):
            server.send(smooth_frame(1), 0.0)
        with pytest.raises(ValueError, match="sdp_path"):
            _ = server.receiver_source


def test_background_encoder_error_reaches_the_caller() -> None:
    """An error in the encoder thread is raised by the next send (or close), never swallowed; the
    queue is drained so the caller does not block on a dead worker."""
    port = free_udp_port_pair()
    server = VideoServer("rtp", port=port, width=W, height=H, fps=FPS, background=True, queue_frames=1)
    try:
        server.send(smooth_frame(0), 0.0)

        def broken(*args, **kwargs):
            raise OSError("encoder exploded")

        server._encode = broken  # the worker looks the method up per frame
        with pytest.raises(RuntimeError, match="encoder thread failed: encoder exploded"):
            for i in range(1, 50):  # the failure lands while these are queued
                server.send(smooth_frame(i), i / FPS)
                time.sleep(0.01)
    finally:
        with pytest.raises(RuntimeError, match="encoder exploded"):
            server.close()
    with pytest.raises(ValueError, match="queue_frames"):
        VideoServer("rtp", port=port, background=True, queue_frames=0)
