"""Frames from videos and image folders; corrupt frames reported, unopenable inputs refused."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest
from vision_synth import Approach, reference_bank, render

from vision.io import FrameSourceError, open_frames
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.types import Intrinsics, Status


def _write_mjpeg(path, frames, corrupt: set[int] = frozenset()) -> None:
    """An MJPEG .mkv (one packet per frame); packets in ``corrupt`` are replaced by garbage."""
    h, w = frames[0].shape[:2]
    with av.open(str(path), "w") as out:
        st = out.add_stream("mjpeg", rate=10)
        st.width, st.height, st.pix_fmt = w, h, "yuvj420p"
        for i, f in enumerate(frames):
            for p in st.encode(av.VideoFrame.from_ndarray(f, format="bgr24")):
                if i in corrupt:
                    bad = av.Packet(b"\xff\xd8" + b"garbage!" * 64)
                    bad.pts, bad.dts, bad.time_base, bad.stream = p.pts, p.dts, p.time_base, st
                    p = bad
                out.mux(p)
        for p in st.encode():
            out.mux(p)


def test_image_folder_sorted_naturally_with_a_corrupt_image(tmp_path) -> None:
    for i in (0, 1, 2, 10):
        cv2.imwrite(str(tmp_path / f"frame{i}.png"), np.full((20, 30, 3), i * 10, np.uint8))
    (tmp_path / "frame3.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    (tmp_path / "notes.txt").write_text("not an image")
    src = open_frames(tmp_path)
    assert src.kind == "images" and len(src) == 5
    got = list(src)
    assert [i for i, _ in got] == [0, 1, 2, 3, 4]
    assert [int(f[0, 0, 0]) if f is not None else None for _, f in got] == [0, 10, 20, None, 100]
    assert src.bad_frames == 1 and "frame3.png" in src.errors[0][1]


def test_video_frames_and_a_corrupt_packet(tmp_path) -> None:
    frames = [np.full((48, 64, 3), 20 * i, np.uint8) for i in range(6)]
    _write_mjpeg(tmp_path / "v.mkv", frames, corrupt={3})
    with open_frames(tmp_path / "v.mkv") as src:
        got = list(src)
        assert src.kind == "video" and src.fps == pytest.approx(10.0)
        assert [i for i, _ in got] == list(range(6))
        assert got[3][1] is None and src.bad_frames == 1 and "pts" in src.errors[0][1]
        for i in (0, 1, 2, 4, 5):
            assert abs(float(got[i][1].mean()) - 20 * i) < 3


def test_unopenable_inputs_fail_before_any_work(tmp_path) -> None:
    with pytest.raises(FrameSourceError, match=f"{tmp_path / 'missing.mp4'} does not exist"):
        open_frames(tmp_path / "missing.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is not a video" * 100)
    with pytest.raises(FrameSourceError, match=f"cannot open video {junk}"):
        open_frames(junk)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FrameSourceError, match="folder with no images"):
        open_frames(tmp_path / "empty")


def test_pipeline_on_a_video_with_a_corrupt_frame_keeps_going(tmp_path) -> None:
    shots = [render(Approach(distance_m=900 - 20 * k, lateral_m=10, glide_deg=5.5)) for k in range(8)]
    _write_mjpeg(tmp_path / "approach.mkv", [s.image for s in shots], corrupt={4})
    pipe = VisionPipeline(PipelineConfig(), reference_bank(), Intrinsics.from_fov(640, 360, 60.0))
    with open_frames(tmp_path / "approach.mkv") as src:
        dets = [pipe.process(frame, shots[i].telemetry) for i, frame in src]
    assert len(dets) == 8 and src.bad_frames == 1
    assert dets[4].status is Status.COASTING and dets[4].bad_frames == 1 and "None" in dets[4].note
    assert all(d.found for i, d in enumerate(dets) if i != 4)  # before and after the bad frame
    assert dets[-1].bad_frames == 1 and dets[3].bad_frames == 0
    assert dets[-1].lateral_offset_m == pytest.approx(10.0, rel=0.15)  # JPEG-compressed frames
