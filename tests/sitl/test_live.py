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


def test_live_gives_the_onboard_process_every_value_the_lockstep_seat_uses(tmp_path: Path) -> None:
    # The same scenario must decide the same way in both modes: the onboard process's configs, built
    # from the argv live mode writes for it, equal the seat's, here with every passed key off its default.
    from sitl.bridges.references import layout_meta
    from sitl.bridges.vision_seat import decision_config, pipeline_config
    from sitl.cli.common import options_from
    from sitl.cli.main import build_parser
    from sitl.offline.onboard_process import OnboardOptions, onboard_configs
    from sitl.sim.live import onboard_argv
    from sitl.world.setup import prepare
    from vision.layout import RunwayLayout
    from vision.references import ReferenceBank

    prep = prepare("cl-parallel-map-error", {
        "vision.edges": "sf", "vision.sf_blur_sigma": 1.2, "vision.sf_noise_gate": 3.5, "vision.edge_max_upscale": 1.5,
        "vision.sf_snap_px": 2,
        "vision.redetect_every": 7,
        "vision.lights": True, "vision.keyframes": True,
        "vision.decision.min_found_fraction": 0.7, "vision.decision.min_confidence": 0.65,
        "vision.decision.max_lateral_offset_m": 3.0, "vision.decision.max_heading_error_deg": 4.0,
        "vision.decision.window_frames": 12, "approach.decision_height_m": 35.0, "camera.pitch_deg": -6.0})
    bank = ReferenceBank("orb", {}, 0.5, meta=layout_meta(prep.world))
    argv = onboard_argv(prep, "udpout:127.0.0.1:14550", tmp_path / "c.sdp", tmp_path / "bank",
                        tmp_path / "i.json", 60.0, tmp_path / "out")
    opts = options_from(build_parser().parse_args(argv), OnboardOptions)
    cfg, decision, layout = onboard_configs(opts, bank)
    seat = pipeline_config(prep)
    assert decision == decision_config(prep)
    assert cfg.edges == seat.edges and cfg.tracker == seat.tracker and cfg.roi == seat.roi
    assert (cfg.runway_width_m, cfg.mount_pitch_deg, cfg.undistort_edges) == \
        (seat.runway_width_m, seat.mount_pitch_deg, seat.undistort_edges)
    # the wrong-runway check's layout: the parallel runway is in it, as in the seat's
    assert layout == RunwayLayout.from_meta(bank.meta) and layout.neighbours
