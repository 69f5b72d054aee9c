"""bench.common: the machine record that goes beside every benchmark figure."""

from __future__ import annotations

import math

import cv2

from bench.common import cpu_model, reference_ms


def test_cpu_model_names_the_processor() -> None:
    name = cpu_model()
    assert isinstance(name, str) and name.strip()


def test_reference_workload_is_timed_and_leaves_opencv_threads_as_they_were() -> None:
    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        ms = reference_ms(repeat=3)
        assert math.isfinite(ms) and 0.05 < ms < 5_000  # a blur, two Sobels, a magnitude, a resize of 1280x720
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(before)
