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
