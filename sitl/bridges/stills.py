"""One frame on a scenario's approach, with its ground truth (``runway-sitl render``).

The aircraft is put on the approach (height from ``height_m``, else ``glideslope_deg``, else the
scenario's glide path through its aim point), the camera drawn, and the truth (corners A-D,
sidelines, distances, intrinsics, pose) computed from the same camera model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from scenes.types import SurfaceId
from sitl.bridges import scenes as bridge
from sitl.bridges.renderer import shared_renderer
from sitl.errors import InputError
from sitl.output.atomic import atomic_write
from sitl.output.tables import dumps_json
from sitl.world.setup import Prepared

MAX_DISTANCE_M = 100_000.0


@dataclass(frozen=True)
class StillOptions:
    """Where the aircraft is (``render``'s flags)."""

    out: str
    distance: float
    ids: str | None = None
    height: float | None = None
    glideslope: float | None = None
    cross: float = 0.0
    pitch: float | None = None
    roll: float = 0.0
    look_at: float | None = None


def _png_path(text: str, option: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".png":
        raise InputError(option, text, "must name a .png file")
    if path.exists() and path.is_dir():
        raise InputError(option, text, "is a folder, not a file")
    return path


def _encode_png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise OSError("could not encode a PNG")
    return buf.tobytes()


def check_still_options(args: StillOptions) -> None:
    """Bad numbers and paths fail before the scenario is even read."""
    _png_path(args.out, "--out")
    if args.ids:
        _png_path(args.ids, "--ids")
    if not (math.isfinite(args.distance) and 0.0 < args.distance <= MAX_DISTANCE_M):
        raise InputError("--distance", str(args.distance), f"must be > 0 and at most {MAX_DISTANCE_M:.0f} m")
    if args.height is not None and not (math.isfinite(args.height) and 0.0 < args.height <= 10_000.0):
        raise InputError("--height", str(args.height), "must be > 0 and at most 10000 m")
    if args.glideslope is not None and not (math.isfinite(args.glideslope) and 0.0 < args.glideslope < 45.0):
        raise InputError("--glideslope", str(args.glideslope), "must be between 0 and 45 degrees")
    for name in ("cross", "pitch", "roll", "look_at"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise InputError(f"--{name.replace('_', '-')}", str(v), "must be a finite number")


def render_still(prep: Prepared, args: StillOptions) -> tuple[Path, Path, Path | None, float]:
    """Render and write the PNG, ``<out>.truth.json`` and optionally the id buffer, each atomically.
    Returns the three paths and the fraction of the runway in view."""
    from scenes.lights import approach_type
    from scenes.surroundings import airport_size
    from scenes.truth import runway_truth, surface_table
    from sitl.bridges.frames import truth_dict

    check_still_options(args)

    out = Path(args.out)
    ids_out = Path(args.ids) if args.ids else None
    sc, world = prep.scenario, prep.world

    # On the approach: the glide path meets the runway at the aim point, as the autopilot flies it.
    gs = sc.approach.glideslope_deg if args.glideslope is None else args.glideslope
    height = args.height if args.height is not None else (args.distance + sc.approach.aim_point_m) * math.tan(
        math.radians(gs))
    path_deg = math.degrees(math.atan2(height, args.distance + sc.approach.aim_point_m))
    pitch = -path_deg if args.pitch is None else args.pitch
    state = bridge.state_at(world, -args.distance, args.cross, height, pitch_deg=pitch, roll_deg=args.roll,
                            speed_m_s=sc.approach.approach_speed_m_s)
    if args.look_at is not None:
        state = bridge.aim_state(world, state, sc.camera, world.runway_to_enu(np.array([args.look_at, 0.0, 0.0])))

    airport = bridge.airport_for(world, sc.seed, sc.weather.runway_surface, scene=sc.scene, source=prep.source)
    intr = bridge.intrinsics_for(sc.camera)
    model = bridge.camera_model_for(sc.camera, state)
    pose = bridge.pose_for(world, state, sc.camera)
    frame = shared_renderer().draw(airport, pose, intr, bridge.weather_for(sc.weather, sc.seed), model,
                                   ids=ids_out is not None, seed=sc.seed)
    truth = runway_truth(airport.runway, pose, intr, model, terrain=airport.terrain)
    truth_path = out.with_suffix(".truth.json")
    doc = {
        "image": out.name,
        "ids_image": ids_out.name if ids_out else None,
        "ids": {s.name.lower(): int(s) for s in SurfaceId},  # the id image holds these raw values
        "scenario": sc.name,
        "airport": world.runway.airport,
        "runway": world.runway.designator,
        "width_px": intr.width,
        "height_px": intr.height,
        "camera": {
            "K": intr.K.tolist(),
            "lens": intr.model,
            "dist_coeffs": intr.dist_coeffs.tolist(),
            "mount": sc.camera.mount,
            "position_enu_m": pose.position.tolist(),
            "rotation_world_from_camera": pose.R.tolist(),
        },
        "aircraft": {
            "along_track_m": -args.distance, "cross_track_m": args.cross, "height_m": height,
            "heading_deg": math.degrees(state.yaw_rad) % 360.0, "pitch_deg": math.degrees(state.pitch_rad),
            "roll_deg": math.degrees(state.roll_rad),
        },
        "truth": truth_dict(truth),
        "airport_size": airport_size(airport),
        "approach_lights": approach_type(airport.runway),
    }
    if frame.ids is not None:
        doc["surfaces"] = {k: round(v, 6) for k, v in surface_table(frame.ids).items()}
    atomic_write(out, _encode_png(frame.rgb[..., ::-1]))
    atomic_write(truth_path, dumps_json(doc))
    if ids_out is not None:
        atomic_write(ids_out, _encode_png(frame.ids))
    return out, truth_path, ids_out, float(truth.visible_fraction)
