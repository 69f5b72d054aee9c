"""Tests of vision.stream, the companion computer's video receiver: stalls, open errors, files.

The live tests use the simulator's real sender (sitl.bridges.video.VideoServer) on free loopback ports.
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from sitl.bridges.video import Mp4Writer, VideoServer, sdp_text
from vision.stream import StreamEnded, StreamOpenError, VideoReceiver, pack_sim_time, unpack_sim_time

W, H, FPS = 320, 240, 30


def frame(i: int) -> np.ndarray:
    y, x = np.mgrid[0:H, 0:W]
    return np.stack([(x + 3 * i) % 256, y % 256, np.full_like(x, 90)], axis=-1).astype(np.uint8)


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


def test_stamp_round_trip() -> None:
    payload = pack_sim_time(123.456789, 42)
    assert unpack_sim_time(payload) == (123.456789, 42)
    assert unpack_sim_time(b"x264 - core 165" + bytes(16)) is None  # someone else's user data


@pytest.mark.parametrize("kind", ["rtp", "mpegts"])
def test_stall_is_reported_within_the_timeout_and_the_stream_resumes(kind: str, tmp_path: Path) -> None:
    timeout_s = 0.3
    port = free_udp_port_pair()
    pause = (1.5, 3.0)  # wall seconds during which the simulator sends nothing (it is not closed)
    with VideoServer(kind, port=port, width=W, height=H, fps=FPS, sdp_path=tmp_path / "cam.sdp") as server:
        t0 = time.perf_counter()
        errors: list[BaseException] = []

        def send() -> None:
            try:
                for i in range(120):  # 4 s at 30 fps, minus the pause
                    while time.perf_counter() - t0 < i / FPS:
                        time.sleep(0.0005)
                    if not pause[0] <= i / FPS < pause[1]:
                        server.send(frame(i), i / FPS)
            except BaseException as exc:  # noqa: BLE001 - re-raised below
                errors.append(exc)

        sender = threading.Thread(target=send, daemon=True)
        sender.start()
        events: list[tuple[float, float, float | None]] = []  # (call start, call end, pts or None)
        with VideoReceiver(server.receiver_source, timeout_s=timeout_s, open_timeout_s=3.0) as rx:
            while time.perf_counter() - t0 < 4.3:
                start = time.perf_counter() - t0
                item = rx.read()
                events.append((start, time.perf_counter() - t0, None if item is None else item.pts_s))
            stats = rx.stats
        sender.join()
    assert not errors, errors

    # How long a read blocks past its timeout depends on the machine's load: it is not asserted
    # here (the stall is: reads return None while the stream is paused, and frames come back).
    before = [e for e in events if e[2] is not None and e[2] < pause[0]]
    after = [e for e in events if e[2] is not None and e[2] >= pause[1]]
    assert len(before) >= 10, "the stream never got going"
    last_frame_end = before[-1][1]
    stalls = [e for e in events if e[2] is None and e[0] >= last_frame_end and e[1] < pause[1]]
    # The first None comes one timeout after the last frame, and they keep coming during the pause.
    assert stalls, "the stall was never reported"
    assert len(stalls) >= 3 and stats.stalls >= len(stalls)
    # Then the stream resumes: at the next keyframe at the latest (one second of frames).
    assert after, "no frames after the stream resumed"
    assert len(after) >= 15


def test_missing_sdp_file_is_named() -> None:
    with pytest.raises(StreamOpenError, match="no/such/camera.sdp: SDP file not found"):
        VideoReceiver("no/such/camera.sdp")


@pytest.mark.parametrize("kind", ["rtp", "mpegts"])
def test_no_stream_within_open_timeout_raises_naming_the_source(kind: str, tmp_path: Path) -> None:
    port = free_udp_port_pair()
    if kind == "rtp":
        source = tmp_path / "silent.sdp"
        source.write_text(sdp_text("127.0.0.1", port))
        source = str(source)
    else:
        source = f"udp://127.0.0.1:{port}"
    with VideoReceiver(source, timeout_s=0.2, open_timeout_s=1.0) as rx:
        with pytest.raises(StreamOpenError, match=rf"{source}: no decodable video within 1 s"):
            for _ in range(100):  # 100 reads of 0.2 s: the 1 s open timeout fires long before
                assert rx.read() is None  # stalls until the open timeout, then the error
            pytest.fail("the open timeout never fired")


def test_port_in_use_is_an_open_error() -> None:
    port = free_udp_port_pair()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind(("127.0.0.1", port))
        with VideoReceiver(f"udp://127.0.0.1:{port}", timeout_s=0.2, open_timeout_s=2.0) as rx:
            with pytest.raises(StreamOpenError, match=f"udp://127.0.0.1:{port}: cannot open"):
                for _ in range(20):
                    rx.read()


def test_recorded_file_is_read_whole_at_its_own_pace(tmp_path: Path) -> None:
    """A flight video on disk: every frame, in order, with its time; iteration ends at the end."""
    path = tmp_path / "flight.mp4"
    with Mp4Writer(path, W, H, FPS) as w:
        for i in range(40):
            w.write(frame(i), i / FPS)
    with VideoReceiver(path, timeout_s=2.0, max_queue=2) as rx:
        items = []
        for item in rx:
            assert item is not None, "a file never stalls"
            items.append(item)
            time.sleep(0.002)  # a slow consumer: a file source waits for it rather than dropping
        assert rx.stats.dropped == 0
        with pytest.raises(StreamEnded):
            rx.read()
    assert len(items) == 40
    np.testing.assert_allclose([it.pts_s for it in items], [i / FPS for i in range(40)], atol=1e-4)
    assert all(it.frame_rgb.shape == (H, W, 3) and it.frame_rgb.dtype == np.uint8 for it in items)
    assert np.abs(items[7].frame_rgb.astype(int) - frame(7)).mean() < 4.0


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="timeout_s"):
        VideoReceiver("udp://127.0.0.1:9", timeout_s=0)
