"""The one place the hall maps its world and scenario into the types scenes/ draws from.

scenes/ knows nothing of scenarios, OurAirports or JSBSim; everything it needs crosses here as
its own plain types (``scenes.types``): the airport in the world's ENU frame, the camera's
intrinsics and image model, the weather, and the camera pose for an aircraft state.

Decisions made here, once:

- The scene is flat: every runway lies on the threshold's tangent plane (z = 0). Over an airport
  the Earth's curvature drops the far end of a 3 km runway by 0.7 m, below what the camera sees.
  Positions of the other runways are exact horizontally (from geodetic coordinates to the
  world's ENU frame); their headings are measured in that frame, not at their own location.
- Surfaces come from the data's codes (``sitl.world.surfaces``: asphalt, concrete, grass, gravel,
  dirt; a poor condition wears the pavement); water runways are refused when the world is built and
  left out among the other runways. ``weather.runway_surface`` restyles the landing runway only
  (``worn``, ``asphalt``, ``concrete``, ``grass-edge``); ``wet`` and ``snow-edges`` are weather and
  act on every surface. ``scene.runway_class`` sets the landing runway's Annex 14 class (auto:
  scenes infers every runway's class from the data, ``scenes.runway_class``).
- Mount offset: ``camera.offset_m`` defaults to the nose position (1.5, 0, 0). A belly mount with
  that value is taken as "not set" and gets the belly position from ``MOUNT_OFFSETS_M``. The rule
  depends on the value only, so a scenario dumped to a run folder and re-run gives the same pose.
- ``scene.elevation`` / ``scene.relief`` / ``scene.water`` / ``scene.imagery`` become
  ``Airport.terrain`` and ``Airport.imagery`` (``sitl.world.terrain``, one cached object per run);
  over an orthophoto the runways are the photo's own unless ``scene.runways_over_imagery``.
  The runways stay at z = 0: the terrain is flattened to the threshold's elevation on the airfield.
- ``scene.assets`` paths are resolved like ``mission`` (``world.scenario_relative``: absolute, the
  working directory, beside the scenario file, the project root) and loaded here, so a missing or
  unreadable mesh is an input error before the first frame. They stand on the runway frame's
  ground plane (``height_m`` above it), with the flat-scene rule above.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from autopilot_stub.state import AircraftState
from scenes.assets import Asset, AssetError, load_asset
from scenes.camera import nose_coverage
from scenes.runway_class import infer_runway_class
from scenes.types import Airport, CameraIntrinsics, CameraModel, CameraPose, RunwayGeometry, Surface, SurfaceId
from scenes.types import Weather as SceneWeather
from sitl.bridges.camera import MOUNT_OFFSETS_M, Mount, camera_pose_enu, camera_to_body
from sitl.config.scenario import Camera, Scene, Weather
from sitl.errors import InputError
from sitl.world import runway_data as data
from sitl.world.model import DEFAULT_WIDTH_M, World, _surface, scenario_relative
from sitl.world.surfaces import surface_info
from sitl.world.terrain import ground_for

SNOW_EDGES_COVER = 0.6  # snow lying on the ground when runway_surface is "snow-edges" and no cover is given
NOSE_DEFAULT_OFFSET_M = (1.5, 0.0, 0.0)  # the scenario schema's default offset_m


# Runways --------------------------------------------------------------------------------------


def scene_surface(data_surface: str, runway_surface: str = "auto", worn: bool = False) -> Surface:
    """The scenes surface for a runway: the data's kind (``sitl.world.surfaces``: asphalt, concrete,
    grass, gravel, dirt; ``worn`` for a poor condition) restyled by the scenario's
    ``weather.runway_surface``. ``asphalt``, ``concrete`` and ``grass-edge`` pave any runway;
    ``worn`` wears a paved one and leaves grass, gravel and dirt as they are."""
    if data_surface == "water":
        raise ValueError("a water runway has no scenes surface (seaplane lanes are not drawn)")
    if runway_surface in ("asphalt", "concrete", "grass-edge"):
        return runway_surface  # type: ignore[return-value]
    if data_surface in ("grass", "gravel", "dirt"):
        return data_surface  # type: ignore[return-value]
    concrete = data_surface.startswith("concrete")
    if runway_surface == "worn" or worn:
        return "concrete-patched" if concrete else "asphalt-worn"
    return "concrete" if concrete else "asphalt"


def marking_designator(ident: str, heading_deg: float) -> str:
    """A designator the Annex 14 markings can paint (1-2 digits, optional L/C/R). Idents such as
    'N' or 'H1' on small fields are replaced by the number the heading gives."""
    norm = data.normalise_designator(ident)
    digits = "".join(c for c in norm if c.isdigit())
    if norm[: len(digits)] == digits and 1 <= len(digits) <= 2 and norm[len(digits):] in ("", "L", "C", "R"):
        return norm
    number = round(heading_deg / 10.0) % 36 or 36
    return f"{number:02d}"


def _record_of(world: World) -> tuple[data.RunwayRecord, data.RunwayEnd, data.RunwayEnd] | None:
    """The OurAirports strip the landing runway comes from: (record, landing end, opposite end)."""
    rw = world.runway
    if rw.source != "ourairports":
        return None
    wanted = data.normalise_designator(rw.designator)
    for rec in data.airport_runways(rw.airport):
        for end, other in ((rec.low, rec.high), (rec.high, rec.low)):
            if data.normalise_designator(end.ident) == wanted:
                return rec, end, other
    return None


def landing_runway(world: World, runway_surface: str = "auto", runway_class: str = "auto") -> RunwayGeometry:
    """The landing runway as scenes draws it: threshold at the ENU origin, the world's heading.
    ``runway_class`` is the scenario's ``scene.runway_class`` (auto: scenes infers it from the data).
    A runway not from the data (the scenario's ``runway_geometry``, or derived from a mission) says
    nothing about its lights: auto infers its class from its size as if it were lighted (a
    2,000 x 45 m runway is precision, a 600 x 20 m strip non-instrument)."""
    rw = world.runway
    if runway_class == "auto" and rw.source != "ourairports":
        surface = scene_surface(rw.surface, runway_surface)
        size_only = RunwayGeometry("09", "27", rw.width_m, rw.length_m, surface=surface, lighted=True)
        runway_class = infer_runway_class(size_only)
    found = _record_of(world)
    opposite_displaced = found[2].displaced_threshold_ft * data.FT if found else 0.0
    # Bad data must not stop a run: keep the displacements inside the pavement.
    displaced = min(max(rw.displaced_threshold_m, 0.0), 0.45 * rw.length_m)
    opposite_displaced = min(max(opposite_displaced, 0.0), 0.45 * rw.length_m)
    return RunwayGeometry(
        designator=marking_designator(rw.designator, rw.heading_deg),
        opposite_designator=marking_designator(rw.opposite_designator or "", (rw.heading_deg + 180.0) % 360.0),
        width_m=rw.width_m,
        length_m=rw.length_m,
        displaced_threshold_m=displaced,
        opposite_displaced_threshold_m=opposite_displaced,
        heading_deg=rw.heading_deg,
        threshold_enu_m=(0.0, 0.0, 0.0),
        surface=scene_surface(rw.surface, runway_surface, surface_info(rw.surface_code).worn),
        lighted=rw.lighted,
        runway_class=None if runway_class == "auto" else runway_class,  # type: ignore[arg-type]
    )


def _other_runway(world: World, rec: data.RunwayRecord) -> RunwayGeometry | None:
    """One more runway of the airport in the world's ENU frame, landing in the direction nearer the
    landing runway's (so its near threshold faces the same approach); None if it cannot be drawn."""
    elev = world.runway.elevation_m
    ends = []
    for end, other in ((rec.low, rec.high), (rec.high, rec.low)):
        p0 = world.enu.to_enu(end.lat_deg, end.lon_deg, elev)
        p1 = world.enu.to_enu(other.lat_deg, other.lon_deg, elev)
        axis = (p1 - p0)[:2]
        between = float(np.hypot(*axis))
        if between < 1.0:
            return None
        heading = math.degrees(math.atan2(axis[0], axis[1])) % 360.0
        ends.append((end, other, p0, axis / between, between, heading))
    ref = world.runway.heading_deg

    def turn(h: float) -> float:
        return abs((h - ref + 180.0) % 360.0 - 180.0)

    end, other, p0, axis, between, heading = min(ends, key=lambda e: turn(e[5]))
    length = rec.length_ft * data.FT if rec.length_ft else between
    width = rec.width_ft * data.FT if rec.width_ft else DEFAULT_WIDTH_M
    displaced = end.displaced_threshold_ft * data.FT
    opposite = other.displaced_threshold_ft * data.FT
    if not (0 <= displaced < length and 0 <= opposite < length - displaced) or width <= 0:
        return None
    threshold = p0[:2] + displaced * axis
    return RunwayGeometry(
        designator=marking_designator(end.ident, heading),
        opposite_designator=marking_designator(other.ident, (heading + 180.0) % 360.0),
        width_m=width,
        length_m=length,
        displaced_threshold_m=displaced,
        opposite_displaced_threshold_m=opposite,
        heading_deg=heading,
        threshold_enu_m=(float(threshold[0]), float(threshold[1]), 0.0),  # flat scene, see the module docstring
        surface=scene_surface(_surface(rec.surface), worn=surface_info(rec.surface).worn),
        lighted=rec.lighted,
    )


def other_runways(world: World) -> tuple[RunwayGeometry, ...]:
    """The airport's other open runways from OurAirports (none for runways not from the data)."""
    found = _record_of(world)
    if found is None:
        return ()
    landing = found[0]
    out = []
    for rec in data.airport_runways(world.runway.airport):
        if rec is landing or rec.closed or _surface(rec.surface) == "water":
            continue  # a closed strip is painted with crosses we do not draw, a seaplane lane is water: left out
        geo = _other_runway(world, rec)
        if geo is not None:
            out.append(geo)
    return tuple(out)


_ASSET_IDS = {"building": SurfaceId.BUILDING, "tree": SurfaceId.TREE}


def assets_for(scene: Scene | None, source: str | Path | None = None) -> tuple[Asset, ...]:
    """The scenario's ``scene.assets`` as scenes takes them, paths resolved against the scenario
    file ``source``; each file is loaded (and cached) now, so a bad one is an ``InputError``."""
    if scene is None or not scene.assets:
        return ()
    src = Path(source) if source is not None else Path.cwd() / "<scenario>"
    out = []
    for i, a in enumerate(scene.assets):
        path = scenario_relative(a.path, src)
        where = f"scene.assets.{i}.path"
        if not path.is_file():
            raise InputError(str(src), where, f"no such asset file: {a.path}")
        try:
            load_asset(path)
        except AssetError as exc:
            raise InputError(str(path), where, exc.problem) from None
        out.append(
            Asset(
                path=str(path.resolve()),
                position_m=(a.along_m, a.cross_m, a.height_m),
                frame="runway",
                heading_deg=a.heading_deg,
                scale=a.scale,
                surface_id=_ASSET_IDS[a.surface],
                colour_rgb=a.colour_rgb,
                up_axis=a.up_axis,
            )
        )
    return tuple(out)


def airport_for(
    world: World,
    seed: int,
    runway_surface: str = "auto",
    *,
    scene: Scene | None = None,
    source: str | Path | None = None,
    runway_class: str | None = None,
) -> Airport:
    """The whole airport of ``world`` for the renderer; ``seed`` places the procedural surroundings,
    ``scene`` (the scenario's block, paths relative to the scenario file ``source``) adds assets, the
    terrain and the orthophoto (``sitl.world.terrain``: built once per run and cached, so every call
    gets the same grid objects), sets the landing runway's class and approach lights, and the
    shoulders; ``runway_class`` sets the class without the rest of ``scene``."""
    ground = ground_for(world, scene, source)
    if runway_class is None:
        runway_class = scene.runway_class if scene is not None else "auto"
    landing = landing_runway(world, runway_surface, runway_class)
    if scene is not None and scene.approach_lights != "auto":
        landing = replace(landing, approach_lights=scene.approach_lights)
    return Airport(
        world.runway.airport,
        landing,
        other_runways(world),
        seed=int(seed),
        assets=assets_for(scene, source),
        terrain=ground.terrain if ground is not None else None,
        imagery=ground.imagery if ground is not None else None,
        # the user's photo shows the field as it is: its runways are drawn over it only on request
        imagery_runways=ground is not None and ground.imagery is not None and not scene.runways_over_imagery,
        shoulders=None if scene is None or scene.shoulders == "auto" else scene.shoulders == "on",
    )


# Camera ---------------------------------------------------------------------------------------


WIPER_PERIOD_S = 1.5  # one sweep out and back


def intrinsics_for(camera: Camera) -> CameraIntrinsics:
    """The sensor's intrinsics (width_px x height_px) and its lens, square pixels, principal point
    at the centre."""
    return CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.k1, camera.k2,
                                     p1=camera.p1, p2=camera.p2, k3=camera.k3, k4=camera.k4, model=camera.lens)


def motion_blur_px(camera: Camera, state: AircraftState) -> tuple[float, float]:
    """(length px, direction deg) of the blur the body rates smear over one exposure.

    The shutter is open for half the frame interval (the 180-degree rule of video cameras). A
    rotation w (camera axes) moves the image centre by (-fx w_y, fy w_x) px/s; translation is
    left out: at approach speeds it smears far less than the attitude wobble does.
    """
    intr = intrinsics_for(camera)
    body_rates = np.array([state.roll_rate_rad_s, state.pitch_rate_rad_s, state.yaw_rate_rad_s])
    w = camera_to_body(camera.pitch_deg).T @ body_rates
    du, dv = -intr.fx * w[1], intr.fy * w[0]
    shutter_s = 0.5 / camera.fps
    return float(math.hypot(du, dv) * shutter_s), float(math.degrees(math.atan2(dv, du)))


def camera_model_for(camera: Camera, state: AircraftState | None = None, time_s: float = 0.0) -> CameraModel:
    """The image model: mount (nose occlusion), noise, MSAA, the sensor (size, grey, compression),
    the windscreen (the wiper where its cycle is at ``time_s``), and motion blur from ``state``'s
    body rates when ``camera.motion_blur`` is on."""
    model = CameraModel(
        mount=camera.mount,
        noise_sigma=camera.noise_sigma,
        nose_top_deg=camera.nose_top_deg,
        msaa_samples=camera.msaa,
        supersample=camera.supersample,
        sensor=camera.sensor,
        compression=camera.compression,
        frame_rate_hz=camera.fps,
        windscreen=camera.windscreen,
        wiper_phase=(time_s / WIPER_PERIOD_S) % 1.0 if camera.wiper else None,
    )
    if camera.motion_blur and state is not None:
        length, angle = motion_blur_px(camera, state)
        model = replace(model, motion_blur_px=length, motion_blur_angle_deg=angle)
    return model


def view_mask_for(camera: Camera) -> np.ndarray | None:
    """The frame's view mask for the vision module's features (``vision.references``): 0 on every
    pixel the nose covers at all, 255 elsewhere; None when the camera sees no airframe (a belly
    mount, or a nose below the frame)."""
    if camera.mount != "nose":
        return None
    covered = nose_coverage(intrinsics_for(camera), camera.nose_top_deg) > 0.0
    if not covered.any():
        return None
    return np.where(covered, 0, 255).astype(np.uint8)


def mount_for(camera: Camera) -> Mount:
    """The camera mount, with the belly default offset rule of the module docstring."""
    offset = tuple(float(v) for v in camera.offset_m)
    if camera.mount == "belly" and offset == NOSE_DEFAULT_OFFSET_M:
        offset = MOUNT_OFFSETS_M["belly"]
    return Mount(camera.mount, camera.pitch_deg, (offset[0], offset[1], offset[2]))


def pose_for(world: World, state: AircraftState, camera: Camera) -> CameraPose:
    """Camera pose in the world's ENU frame for an aircraft state (exact across curvature)."""
    position, rotation = camera_pose_enu(world, state, mount_for(camera))
    return CameraPose.from_arrays(position, rotation)


def weather_for(weather: Weather, seed: int) -> SceneWeather:
    """The scenario's weather as scenes takes it; ``seed`` fixes what persists (lens drops)."""
    cover = weather.snow_cover
    if cover is None:
        cover = SNOW_EDGES_COVER if weather.runway_surface == "snow-edges" else 0.0
    return SceneWeather(
        visibility_m=weather.visibility_m,
        rain=weather.rain,
        snow=weather.snow,
        snow_cover=cover,
        wet_runway=True if weather.runway_surface == "wet" else None,  # None: wet when it rains
        sun_azimuth_deg=weather.sun_azimuth_deg,
        sun_elevation_deg=weather.sun_elevation_deg,
        night=weather.night,
        overcast=weather.overcast,
        seed=int(seed),
        turbidity=weather.turbidity,
        clouds=weather.clouds,
        cloud_base_m=weather.cloud_base_m,
    )


# Aircraft states off the flight model -----------------------------------------------------------


def state_at(
    world: World,
    along_m: float,
    cross_m: float,
    height_m: float,
    *,
    heading_deg: float | None = None,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    speed_m_s: float = 0.0,
    time_s: float = 0.0,
) -> AircraftState:
    """An aircraft state at a runway-frame position, for single frames and datasets (no JSBSim).

    ``heading_deg`` defaults to the runway heading; the velocity is along it at ``speed_m_s``.
    """
    lat, lon, alt = world.runway_to_geodetic(along_m, cross_m, height_m)
    heading = world.runway.heading_deg if heading_deg is None else heading_deg
    psi = math.radians(heading)
    return AircraftState(
        time_s=time_s, lat_deg=lat, lon_deg=lon, alt_msl_m=alt, height_agl_m=height_m,
        vel_north_m_s=speed_m_s * math.cos(psi), vel_east_m_s=speed_m_s * math.sin(psi), vel_down_m_s=0.0,
        roll_rad=math.radians(roll_deg), pitch_rad=math.radians(pitch_deg), yaw_rad=psi,
        roll_rate_rad_s=0.0, pitch_rate_rad_s=0.0, yaw_rate_rad_s=0.0,
        airspeed_m_s=speed_m_s, alpha_rad=0.0, beta_rad=0.0, on_ground=height_m <= 0.0,
    )


def aim_state(world: World, state: AircraftState, camera: Camera, target_enu_m: np.ndarray) -> AircraftState:
    """``state`` turned (heading and pitch, roll kept) so the camera's boresight passes through
    ``target_enu_m``. Iterated on the real pose, so the mount offset and the curvature tilt are
    taken into account."""
    target = np.asarray(target_enu_m, dtype=float)
    s = state
    for _ in range(12):  # with roll the two corrections couple: a few more rounds to converge
        pose = pose_for(world, s, camera)
        cam = pose.R.T @ (target - pose.position)
        right, down, fwd = cam
        yaw_err = math.atan2(right, fwd)  # target right of the boresight: turn right
        pitch_err = math.atan2(-down, math.hypot(right, fwd))  # target above: pitch up
        s = replace(s, yaw_rad=s.yaw_rad + yaw_err, pitch_rad=s.pitch_rad + pitch_err)
        if abs(yaw_err) < 1e-10 and abs(pitch_err) < 1e-10:
            break
    return s
