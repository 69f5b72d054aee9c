"""Frames from a video file (PyAV) or a folder of still images, for offline runs and real footage.

:func:`open_frames` checks the input can be read *before* any work starts (a missing file, a
folder without images, a file no demuxer understands or without a video stream raise
:class:`FrameSourceError` naming the input). Iterating yields ``(index, frame)`` with ``frame`` a
``(H, W, 3)`` uint8 BGR array, or None for a frame that could not be decoded: a corrupt frame in
the middle of a video is reported (``errors``, ``bad_frames``), not fatal, so the pipeline can
count it and coast.

Indices count frames in stream order: for a video, one per decoded frame plus one per packet
that failed to decode (intra-only codecs such as MJPEG have one frame per packet; for codecs
with inter-frame prediction a failed packet may stand for a frame that is simply missing).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import av
import cv2
import numpy as np

__all__ = ["IMAGE_EXTENSIONS", "FrameSource", "FrameSourceError", "open_frames"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


class FrameSourceError(OSError):
    """The input cannot be opened as frames; the message names it and says why."""


def _natural_key(p: Path) -> list[object]:
    """frame2.png before frame10.png."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


class FrameSource:
    """An opened video file or image folder; iterate for ``(index, frame or None)``.

    Attributes:
        path: the input. kind: ``"video"`` or ``"images"``. fps: frames per second if known.
        bad_frames: frames that could not be decoded so far. errors: ``(index, message)`` of each.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.bad_frames = 0
        self.errors: list[tuple[int, str]] = []
        self.fps: float | None = None
        self._container: av.container.InputContainer | None = None
        self._images: list[Path] = []
        if not self.path.exists():
            raise FrameSourceError(f"frame source {self.path} does not exist")
        if self.path.is_dir():
            self.kind = "images"
            self._images = sorted((p for p in self.path.iterdir()
                                   if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS), key=_natural_key)
            if not self._images:
                raise FrameSourceError(f"frame source {self.path} is a folder with no images "
                                       f"({', '.join(IMAGE_EXTENSIONS)})")
            return
        self.kind = "video"
        try:
            self._container = av.open(str(self.path), mode="r")
        except (av.error.FFmpegError, OSError, ValueError) as exc:
            raise FrameSourceError(f"cannot open video {self.path}: {exc}") from exc
        if not self._container.streams.video:
            self._container.close()
            raise FrameSourceError(f"{self.path} has no video stream")
        rate = self._container.streams.video[0].average_rate
        self.fps = float(rate) if rate else None

    def __len__(self) -> int:
        """Number of frames if known without decoding (image folders; videos whose header says)."""
        if self.kind == "images":
            return len(self._images)
        n = self._container.streams.video[0].frames if self._container else 0
        if not n:
            raise TypeError(f"{self.path}: the number of frames is not known before decoding")
        return int(n)

    def _bad(self, index: int, msg: str) -> tuple[int, None]:
        self.bad_frames += 1
        self.errors.append((index, msg))
        return index, None

    def __iter__(self) -> Iterator[tuple[int, np.ndarray | None]]:
        if self.kind == "images":
            for i, p in enumerate(self._images):
                img = cv2.imread(str(p), cv2.IMREAD_COLOR)
                yield (i, img) if img is not None else self._bad(i, f"{p.name}: cannot decode image")
            return
        yield from self._iter_video()

    def _iter_video(self) -> Iterator[tuple[int, np.ndarray | None]]:
        c = self._container
        if c is None:
            raise FrameSourceError(f"{self.path} is closed")
        stream = c.streams.video[0]
        index = 0
        packets = c.demux(stream)
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                break
            except av.error.FFmpegError as exc:  # a broken container: what was read stands
                yield self._bad(index, f"demux error: {exc}")
                break
            try:
                frames = packet.decode()
            except av.error.FFmpegError as exc:
                yield self._bad(index, f"cannot decode packet at pts {packet.pts}: {exc}")
                index += 1
                continue
            for f in frames:
                if f.is_corrupt:
                    yield self._bad(index, f"frame {index} flagged corrupt by the decoder")
                else:
                    yield index, f.to_ndarray(format="bgr24")
                index += 1

    def close(self) -> None:
        if self._container is not None:
            self._container.close()
            self._container = None

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_frames(path: str | Path) -> FrameSource:
    """Open a video file or an image folder (see the module docstring); raises
    :class:`FrameSourceError` at once if it cannot be read."""
    return FrameSource(path)
