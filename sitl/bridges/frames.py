"""The camera in the lockstep loop: render each frame, compute its ground truth, record both.

``FrameRecorder`` is a frame hook (``hook(time_s, AircraftState)``, called by the loop at the
camera's frame rate). Per frame it renders the image from the scenario's camera on the
aircraft, computes ``scenes.truth.runway_truth`` from the same pose and camera model, appends
one row to the ground-truth table, writes the frame to the run's MP4 (``sitl.bridges.video.Mp4Writer``,
stamped with the frame's simulated time) when asked, and hands the frame to its listeners (the
vision pipeline plugs in there: it gets the frame, while the truth and the state are for scoring).

The MP4 appears at ``video_path`` only when ``close()`` succeeds (the writer stages it under a
hidden name); ``abort()``, or an exception inside ``with FrameRecorder(...)``, leaves nothing.

Frame-to-frame randomness (rain streaks, snowflakes, sensor noise) is seeded from the scenario
seed and the frame index, so a run is reproducible image for image.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from autopilot_stub.state import AircraftState
from scenes.renderer import Renderer
from scenes.truth import CORNER_NAMES, RunwayTruth, runway_truth
from scenes.types import Frame
from sitl.bridges import scenes as bridge
from sitl.bridges.video import Mp4Writer
from sitl.config.scenario import Scenario
from sitl.errors import InputError
from sitl.world.model import World

FrameListener = Callable[[float, Frame, RunwayTruth, AircraftState], None]

SEGMENTS = ("left_sideline", "right_sideline", "centreline")
SCALARS = (
    "visible_fraction",
    "unoccluded_fraction",
    "slant_distance_m",
    "along_track_distance_m",
    "cross_track_m",
    "height_above_threshold_m",
    "vertical_path_angle_deg",
    "lateral_path_angle_deg",
    "threshold_azimuth_deg",
    "threshold_elevation_deg",
)
TRUTH_COLUMNS: tuple[str, ...] = (
    "time_s",
    "frame",
    *(f"{axis}_{c}" for c in CORNER_NAMES for axis in ("x", "y")),
    "corners_in_front",
    *(f"{seg}_{end}" for seg in SEGMENTS for end in ("u0", "v0", "u1", "v1")),
    "occluded",
    *SCALARS,
    # the segments in the undistorted image (``RunwayTruth.<seg>_und_px``): NaN for a pinhole lens,
    # whose segments above are already straight lines (and then the columns only add, the ones
    # above keep their values)
    *(f"{seg}_und_{end}" for seg in SEGMENTS for end in ("u0", "v0", "u1", "v1")),
)


def frame_seed(scenario_seed: int, index: int) -> int:
    """The renderer's per-frame seed: independent streams per frame, the same every run."""
    return int(np.random.SeedSequence([int(scenario_seed), int(index)]).generate_state(1)[0])


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def truth_row(truth: RunwayTruth) -> dict[str, float | bool]:
    """One frame's ground truth as flat columns (NaN where a corner or segment is not in view)."""
    row: dict[str, float | bool] = {}
    for name, (u, v) in zip(CORNER_NAMES, truth.corners_px, strict=True):
        row[f"x_{name}"] = float(u)
        row[f"y_{name}"] = float(v)
    row["corners_in_front"] = bool(truth.corners_in_front)
    for seg in SEGMENTS:
        px = getattr(truth, f"{seg}_px")
        values = np.full(4, np.nan) if px is None else np.asarray(px, dtype=float).reshape(4)
        for end, value in zip(("u0", "v0", "u1", "v1"), values, strict=True):
            row[f"{seg}_{end}"] = float(value)
    row["occluded"] = bool(truth.occluded)
    for name in SCALARS:
        row[name] = float(getattr(truth, name))
    for seg in SEGMENTS:
        px = getattr(truth, f"{seg}_und_px", None)
        values = np.full(4, np.nan) if px is None else np.asarray(px, dtype=float).reshape(4)
        for end, value in zip(("u0", "v0", "u1", "v1"), values, strict=True):
            row[f"{seg}_und_{end}"] = float(value)
    return row


def truth_dict(truth: RunwayTruth) -> dict[str, object]:
    """The ground truth as JSON-ready values: corners by name, segments as [[u0, v0], [u1, v1]],
    None where something is not in view (JSON has no NaN)."""
    out: dict[str, object] = {
        "corners_px": {
            n: None if not np.all(np.isfinite(uv)) else [float(uv[0]), float(uv[1])]
            for n, uv in zip(CORNER_NAMES, truth.corners_px, strict=True)
        },
        "corners_in_front": bool(truth.corners_in_front),
    }
    for seg in SEGMENTS:
        px = getattr(truth, f"{seg}_px")
        out[f"{seg}_px"] = None if px is None else [[float(a), float(b)] for a, b in np.asarray(px)]
    for side in ("left", "right"):  # through a distorted lens the sidelines are curves: their polylines
        curve = getattr(truth, f"{side}_sideline_curve_px")
        if curve is not None and len(curve) > 2:
            out[f"{side}_sideline_curve_px"] = [[round(float(a), 3), round(float(b), 3)] for a, b in curve]
    for seg in SEGMENTS:  # a distorted lens's segments in the undistorted image (absent for a pinhole)
        px = getattr(truth, f"{seg}_und_px", None)
        if px is not None:
            out[f"{seg}_und_px"] = [[float(a), float(b)] for a, b in np.asarray(px)]
    out["occluded"] = bool(truth.occluded)
    for name in SCALARS:
        out[name] = _finite(getattr(truth, name))
    return out


class FrameRecorder:
    """Frame hook of the lockstep loop: renders, computes the truth, records, notifies listeners.

    ``video_path``: write the frames to this MP4 (the camera size must be even: yuv420p).
    ``keep_frames``: keep every ``Frame``, ``RunwayTruth`` and state in memory (tests, short runs).
    ``ids``: also read back the surface-id buffer (for checks and labels; costs a readback).
    """

    def __init__(
        self,
        world: World,
        scenario: Scenario,
        renderer: Renderer,
        video_path: str | Path | None = None,
        keep_frames: bool = False,
        *,
        ids: bool = False,
        source: str | Path | None = None,
    ) -> None:
        self.world = world
        self.scenario = scenario
        self.renderer = renderer
        self.camera = scenario.camera
        # source: the scenario file, to resolve scene.assets paths beside it.
        self.airport = bridge.airport_for(world, scenario.seed, scenario.weather.runway_surface,
                                          scene=scenario.scene, source=source)
        self.intrinsics = bridge.intrinsics_for(self.camera)
        self.weather = bridge.weather_for(scenario.weather, scenario.seed)
        self.keep_frames = keep_frames
        self.ids = ids
        self.frames: list[Frame] = []
        self.truths: list[RunwayTruth] = []
        self.states: list[AircraftState] = []
        self._listeners: list[FrameListener] = []
        self._columns: dict[str, list] = {c: [] for c in TRUTH_COLUMNS}
        self.count = 0
        self.video_path = Path(video_path) if video_path is not None else None
        self._video: Mp4Writer | None = None
        if self.video_path is not None:
            for name in ("width_px", "height_px"):
                if getattr(self.camera, name) % 2:
                    raise InputError("scenario", f"camera.{name}", f"must be even to write video (got "
                                     f"{getattr(self.camera, name)}; H.264 in yuv420p halves the colour planes)")
            self._video = Mp4Writer(self.video_path, self.camera.width_px, self.camera.height_px, self.camera.fps)

    def add_listener(self, listener: FrameListener) -> None:
        """Call ``listener(time_s, frame, truth, state)`` after each frame is rendered."""
        self._listeners.append(listener)

    def warm_up(self, state: AircraftState) -> None:
        """Draw one frame from ``state`` and discard it: builds the airport's textures and
        geometry and has llvmpipe compile the shaders (seconds, the first time). Nothing is
        recorded, counted or passed on."""
        pose = bridge.pose_for(self.world, state, self.camera)
        self.renderer.draw(self.airport, pose, self.intrinsics, self.weather,
                           bridge.camera_model_for(self.camera, state), seed=0)

    def __call__(self, time_s: float, state: AircraftState) -> None:
        pose = bridge.pose_for(self.world, state, self.camera)
        model = bridge.camera_model_for(self.camera, state, time_s)  # per frame: the blur follows the rates
        t_render = time.monotonic()  # CLOCK_MONOTONIC: comparable across processes (live-mode latency)
        frame = self.renderer.draw(
            self.airport, pose, self.intrinsics, self.weather, model,
            ids=self.ids, seed=frame_seed(self.scenario.seed, self.count),
        )
        frame.meta["render_start_monotonic_s"] = t_render
        truth = runway_truth(self.airport.runway, pose, self.intrinsics, model, terrain=self.airport.terrain)
        row = {"time_s": float(time_s), "frame": self.count, **truth_row(truth)}
        for name in TRUTH_COLUMNS:
            self._columns[name].append(row[name])
        if self.keep_frames:
            self.frames.append(frame)
            self.truths.append(truth)
            self.states.append(state)
        self.count += 1
        if self._video is not None:
            self._video.write(frame.rgb, time_s)
        for listener in self._listeners:
            listener(time_s, frame, truth, state)

    def close(self) -> Path | None:
        """Finish the MP4 (if any) and move it into place; returns its path."""
        if self._video is None:
            return None
        video, self._video = self._video, None
        return video.close()

    def abort(self) -> None:
        """Drop the MP4 being written (a failed run leaves no video)."""
        if self._video is not None:
            video, self._video = self._video, None
            video.abort()

    def __enter__(self) -> FrameRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def truth_table(self) -> dict[str, list]:
        """The ground truth so far as columns (``sitl.output.tables.table_from_columns`` takes it)."""
        return {k: list(v) for k, v in self._columns.items()}
