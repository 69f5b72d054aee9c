"""Shared helpers for benchmarks."""

from __future__ import annotations

import contextlib
import os
import statistics
import time
import types
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Figure:
    """One measured figure: what, how much, in which unit, against which goal."""

    name: str
    value: float
    unit: str
    goal: str = ""
    note: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


def set_affinity(cores: set[int] | range) -> None:
    """Set the CPU affinity of every thread of this process. ``os.sched_setaffinity(0, ...)`` sets
    the calling thread's only: the threads llvmpipe, OpenCV or libx264 started earlier would keep
    the old set (a renderer made under a one-core pin stays on that core for the process's life)."""
    if not hasattr(os, "sched_setaffinity"):
        return
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.sched_setaffinity(tid, cores)
        except OSError:  # the thread ended meanwhile
            pass


def pin_one_core() -> None:
    """Pin this process (every thread of it) to one core, so 'on one core' figures mean what they say."""
    if hasattr(os, "sched_getaffinity"):
        set_affinity({min(os.sched_getaffinity(0))})


def unpin() -> None:
    """Every core again, for every thread (see :func:`set_affinity`)."""
    if hasattr(os, "sched_setaffinity"):
        set_affinity(range(os.cpu_count() or 1))


@contextlib.contextmanager
def cpu_stage_clock() -> Iterator[None]:
    """Within the block, :mod:`vision.pipeline` times its stages (``Detection.timings_ms``) by this
    thread's CPU clock (``time.thread_time``) instead of the wall clock: on a machine shared with
    other jobs the wall clock also counts the time spent waiting for the core."""
    import vision.pipeline

    saved = vision.pipeline.time
    vision.pipeline.time = types.SimpleNamespace(perf_counter=time.thread_time)
    try:
        yield
    finally:
        vision.pipeline.time = saved


def median_time(fn: Callable[[], object], repeat: int = 20, warmup: int = 2,
                clock: Callable[[], float] = time.perf_counter) -> float:
    """Median time of ``fn()`` in seconds: wall time, or ``clock=time.process_time`` for CPU time
    (on a loaded machine the wall time counts other processes)."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return statistics.median(samples)


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or what :mod:`platform` says where that is missing."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def reference_ms(repeat: int = 41) -> float:
    """Median thread-CPU time (ms) of a fixed single-threaded workload of the kind the vision
    benchmarks run (OpenCV filters, a magnitude and a resize on a 1280x720 frame): the machine's
    speed at that moment. The same code measured minutes apart on this shared 2-core machine ran
    30 % slower in one minute than in the next, so a figure is best compared with another through
    the reference measured beside it (figure / reference_ms). Every output is preallocated: with
    fresh arrays each call, glibc's first large allocations are fresh pages (page faults), and the
    same work measured 15-20 ms in a new process and 4 ms after a benchmark had run."""
    import cv2
    import numpy as np

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        img = np.random.default_rng(0).integers(0, 256, (720, 1280), np.uint8)
        g = np.empty_like(img)
        gx, gy, mag = (np.empty(img.shape, np.float32) for _ in range(3))
        small = np.empty((360, 640), np.float32)

        def work() -> None:
            cv2.GaussianBlur(img, (5, 5), 1.2, dst=g)
            cv2.Sobel(g, cv2.CV_32F, 1, 0, dst=gx, ksize=3)
            cv2.Sobel(g, cv2.CV_32F, 0, 1, dst=gy, ksize=3)
            cv2.magnitude(gx, gy, magnitude=mag)
            cv2.resize(mag, (640, 360), dst=small, interpolation=cv2.INTER_AREA)

        return 1e3 * median_time(work, repeat=repeat, warmup=5, clock=time.thread_time)
    finally:
        cv2.setNumThreads(threads)
