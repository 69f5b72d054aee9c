"""Live-mode bookkeeping: frames lost between the processes, render-to-result latency and the
pacing lag. The end-to-end live runs are in tests/closed_loop/test_live_vs_lockstep.py (slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.sim.live import LiveRun, _lost_frames, _render_to_result_ms
from sitl.sim.runner import lag_summary

FPS = 30.0


def _frame_times(path: Path, rows: list[tuple[float, float, float, int]]) -> Path:
    path.write_text("stream_time_s,received_monotonic_s,done_monotonic_s,processed\n"
                    + "".join(f"{a!r},{b!r},{c!r},{d}\n" for a, b, c, d in rows), encoding="utf-8")
    return path


def test_lost_frames_count_only_the_window_the_onboard_module_listened_to(tmp_path: Path) -> None:
    streamed = [k / FPS for k in range(100)]
    # joined at frame 5, left after frame 80 (touchdown), missed frames 40 and 41 in between
    got = [t for k, t in enumerate(streamed) if 5 <= k <= 80 and k not in (40, 41)]
    path = _frame_times(tmp_path / "frame_times.csv", [(t, 1.0, 1.01, 1) for t in got])
    assert _lost_frames(path, streamed) == (76, 2)
    assert _lost_frames(tmp_path / "missing.csv", streamed) == (0, 0)


def test_render_to_result_joins_on_the_exact_stream_time(tmp_path: Path) -> None:
    rendered = {0.1: 10.0, 0.2: 10.1, 0.3: 10.2}
    path = _frame_times(tmp_path / "frame_times.csv",
                        [(0.1, 10.05, 10.06, 0), (0.2, 10.15, 10.17, 1), (0.3, 10.25, 10.28, 1)])
    ms, n = _render_to_result_ms(path, rendered)
    assert n == 3 and ms == pytest.approx([70.0, 80.0])  # the unprocessed frame has no result
    run = LiveRun(None, {}, "", 3, 0.1, ms, n, 5.0, 3, 0)  # type: ignore[arg-type]
    s = run.latency_summary()
    assert s["frames_lost"] == 0 and s["frames_streamed_while_listening"] == 3
    assert s["render_to_result_ms_median"] == pytest.approx(75.0)
    assert s["render_to_result_ms_max"] == pytest.approx(80.0)


def testlag_summary_tells_a_run_that_kept_time_from_one_that_fell_behind() -> None:
    kept = lag_summary([0.0, 0.002, 0.0, 0.004] * 50)
    assert kept["lag_s_max"] == pytest.approx(0.004) and kept["ticks_late_over_0_1_s"] == 0
    behind = lag_summary([0.01 * k for k in range(200)])  # a lag that grows by 10 ms a tick
    assert behind["lag_s_final"] == pytest.approx(1.99) and behind["ticks_late_over_0_1_s"] == 189
    assert lag_summary([])["ticks"] == 0
