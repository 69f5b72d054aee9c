"""The renderer: one moderngl EGL context, built once and reused for many frames.

``Renderer.draw(airport, pose, intrinsics, weather, model)`` returns a ``Frame`` with the RGB
image and, from the same draw (multiple render targets), the surface ids and the camera depth.

Pass order (one frame):
1. flat layers in painter's order — ground, taxiways/apron, other runways, the landing runway.
   They are all on z = 0, so ordering them avoids z-fighting at any range without depth bias;
   they still write correct depth for what follows. What cannot be seen is not shaded
   (``Renderer.occlusion``, on by default, the same bytes): depth 0 is first written over the
   pixels the nose of a nose camera hides entirely, then the landing runway is drawn and its
   pixels set to depth 0 too, the other layers drawn with the depth test '<' and no depth
   writes (llvmpipe's early depth test skips their fragments there), and a depth-only pass
   writes the depth the painter's order gives. On llvmpipe this takes a third off a frame close
   to the runway, where the ground under the runway and the pavement under the nose cost most.
2. solids (buildings, trees, and the mesh assets of ``scenes.assets``) with depth test '<';
3. the sky at the far plane ('<=');
4. runway lights as additive point sprites into the radiance target only;
5. a 1×1 metering pass (auto-exposure) and the final lens/sensor pass (``post_shaders``);
6. readback, then the image model on the CPU (``scenes.camera``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import moderngl
import numpy as np

from scenes import camera as camera_model
from scenes import gl_device, shaders, terrain
from scenes import post_shaders as post
from scenes.airport import build_geometry, runway_quad
from scenes.assets import asset_solid_rows, asset_stamp
from scenes.flat_layers import FlatLayer, flat_features, unit_grid
from scenes.geometry import camera_from_world, gl_projection
from scenes.lights import LIGHT_ID_FS
from scenes.sky_gl import SkyMap, glare_of, glare_rects, sky_dome, sky_uniforms, sun_behind_clouds
from scenes.surfaces import MARKER_ALBEDO, paint_wear, surface_look
from scenes.targets import RenderTargets
from scenes.textures import FIELDS_EXTENT_M, fields_texture, runway_texture
from scenes.types import (
    Airport,
    CameraIntrinsics,
    CameraModel,
    CameraPose,
    Frame,
    SurfaceId,
    Weather,
)
from scenes.weather import (
    HAZE_LAYER_M,
    Lighting,
    auto_exposure,
    lens_drops,
    lighting,
    rain_streaks,
    snowflakes,
)

SYSTEM_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"
GROUND_HALF_EXTENT_M = 120_000.0


class RendererUnavailable(RuntimeError):
    """No EGL / OpenGL 3.3 context could be created."""


def _checked_inputs(airport: Airport, pose: CameraPose, intrinsics: CameraIntrinsics, weather: Weather | None,
                    model: CameraModel | None) -> tuple[Weather, CameraModel]:
    """TypeError naming the argument that is not what ``draw`` takes; the weather and model, defaulted."""
    for name, value, kind in (("airport", airport, Airport), ("pose", pose, CameraPose),
                              ("intrinsics", intrinsics, CameraIntrinsics)):
        if not isinstance(value, kind):
            raise TypeError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    weather = Weather() if weather is None else weather
    model = CameraModel() if model is None else model
    if not isinstance(weather, Weather) or not isinstance(model, CameraModel):
        raise TypeError("weather must be a Weather and model a CameraModel")
    return weather, model


def create_context(device: str | int | None = None) -> moderngl.Context:
    """A headless OpenGL ≥ 3.3 context through EGL on the device ``device`` chooses
    (``scenes.gl_device``: "auto" prefers a GPU over llvmpipe, "llvmpipe", or an index), or a
    clear error saying what to install. A spec naming no device raises ``gl_device.DeviceError``."""
    try:
        ctx, _ = gl_device.open_device(device, require=330)
    except gl_device.DeviceError:
        raise
    except Exception as exc:  # moderngl raises plain Exception subclasses from the loader
        raise RendererUnavailable(
            "scenes: could not create an OpenGL 3.3 context through EGL "
            f"({type(exc).__name__}: {exc}). On Debian/Ubuntu install the Mesa EGL drivers: "
            f"apt-get install {SYSTEM_PACKAGES}"
        ) from exc
    if ctx.version_code < 330:
        version = ctx.version_code
        ctx.release()
        raise RendererUnavailable(f"scenes: OpenGL {version} < 3.3; install {SYSTEM_PACKAGES}")
    return ctx


def _uniform(prog: moderngl.Program, name: str):
    """The uniform, or None if the compiler optimised it away. A Program has no ``__contains__``,
    so ``name in prog`` walks its members: ~0.7 ms of Python per frame at ~120 uniform writes."""
    members = getattr(prog, "_members", None)  # what prog[name] reads (moderngl 5.x)
    if members is None:
        return prog[name] if name in prog else None
    return members.get(name)


def _set(prog: moderngl.Program, name: str, value) -> None:
    """Set a uniform if the compiler kept it (unused uniforms are optimised away)."""
    u = _uniform(prog, name)
    if u is not None:
        u.value = value


def _mat(prog: moderngl.Program, name: str, m: np.ndarray) -> None:
    u = _uniform(prog, name)
    if u is not None:
        u.write(np.ascontiguousarray(m.T, dtype="f4").tobytes())  # GL is column-major


@dataclass
class _Runway:
    layer: FlatLayer
    paint: moderngl.Texture
    paint_map: tuple[float, float, float, float]
    surface: str
    width_m: float
    paint_id: SurfaceId  # the paint's id (the surface's own is in the layer's vertices)
    wear: float  # paint wear (scenes.surfaces.paint_wear)


@dataclass
class _AirportGPU:
    fields: moderngl.Texture
    ground: FlatLayer
    pavements: FlatLayer | None  # every pavement quad, one draw in painter's order
    runways: list[_Runway]
    solids: moderngl.VertexArray | None
    lights: moderngl.VertexArray | None
    n_lights: int
    light_ids: moderngl.VertexArray | None  # the lamps' discs into the id buffer (SurfaceId.LIGHT)
    terrain: terrain.TerrainGPU | None = None  # the ground when the airport has terrain or imagery


class Renderer:
    """Owns the GL context, programs and framebuffers; draws frames on request.

    Not thread-safe; use one per process. Airports and framebuffer sizes are cached, so the
    first frame of a new airport or size is slower than the next ones.
    """

    def __init__(self, device: str | int | None = None) -> None:
        self.ctx = create_context(device)
        self.gl_renderer = str(self.ctx.info.get("GL_RENDERER", "?"))  # which device draws (result.json)
        c, ctx = shaders.COMMON, self.ctx
        # the ground and pavement programs of this frame's weather (``_use_flat_programs``)
        self._flat_programs: dict[tuple[str, shaders.FlatFeatures], moderngl.Program] = {}
        self._use_flat_programs(shaders.FlatFeatures())
        self._solid = ctx.program(vertex_shader=c + shaders.SOLID_VS, fragment_shader=c + shaders.SOLID_FS)
        self._sky = ctx.program(vertex_shader=c + shaders.SKY_VS,
                                fragment_shader=c + shaders.sky_fragment_shader(False))
        self._sky_clouds = ctx.program(vertex_shader=c + shaders.SKY_VS,
                                       fragment_shader=c + shaders.sky_fragment_shader(True))
        self._light = ctx.program(vertex_shader=c + shaders.LIGHT_VS, fragment_shader=c + shaders.LIGHT_FS)
        self._light_id = ctx.program(vertex_shader=c + shaders.LIGHT_VS, fragment_shader=c + LIGHT_ID_FS)
        self._resolve = ctx.program(vertex_shader=post.FULLSCREEN_VS, fragment_shader=post.RESOLVE_FS)
        self._sprite = ctx.program(vertex_shader=post.SPRITE_VS, fragment_shader=post.SPRITE_FS)
        self._veil = ctx.program(vertex_shader=post.FULLSCREEN_VS, fragment_shader=post.VEIL_FS)
        self._glare = ctx.program(vertex_shader=post.RECT_VS, fragment_shader=post.GLARE_CORE_FS)
        self._halo = ctx.program(vertex_shader=post.GLARE_HALO_VS, fragment_shader=post.GLARE_HALO_FS)
        grid = ctx.buffer(unit_grid(*post.GLARE_GRID).tobytes())
        self._halo_grid = ctx.vertex_array(self._halo, [(grid, "2f", "in_uv")])
        self._drop = ctx.program(vertex_shader=post.DROP_VS, fragment_shader=post.DROP_FS)
        self._sun = ctx.program(vertex_shader=c + shaders.SUN_VS, fragment_shader=c + shaders.SUN_FS)
        self._flat_depth = ctx.program(vertex_shader=c + shaders.FLAT_VS, fragment_shader=shaders.DEPTH_ONLY_FS)
        self._flat_occlude = ctx.program(vertex_shader=c + shaders.FLAT_VS, fragment_shader=shaders.OCCLUDE_FS)
        self._nose_occlude = ctx.program(vertex_shader=shaders.NOSE_VS, fragment_shader=shaders.DEPTH_ONLY_FS)
        self._terrain: dict[tuple[bool, ...], moderngl.Program] = {}  # land programs, compiled when first needed
        self._sky_map: SkyMap | None = None  # the sky for the water's reflections, made when first needed
        self._fullscreen = {id(p): ctx.vertex_array(p, []) for p in (self._resolve, self._veil, self._glare)}
        self.glare_crop = True  # draw the glare only where it changes a pixel (the same bytes; False: everywhere)
        self.occlusion = True  # skip what cannot be seen (the same bytes; False: the plain painter's order)
        dome, dome_idx = sky_dome()
        dome_vbo, dome_ibo = ctx.buffer(dome.tobytes()), ctx.buffer(dome_idx.tobytes())
        self._dome = ctx.vertex_array(self._sky, [(dome_vbo, "3f", "in_dir")], dome_ibo)
        self._dome_clouds = ctx.vertex_array(self._sky_clouds, [(dome_vbo, "3f", "in_dir")], dome_ibo)
        quad = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], "f4")
        self._sun_quad = ctx.vertex_array(self._sun, [(ctx.buffer(quad.tobytes()), "2f", "in_corner")])
        self._targets: dict[tuple[int, int, int], RenderTargets] = {}
        # nose occluders per (intrinsics, nose_top_deg): vertex array and its buffer, or None
        self._hidden: dict[tuple[CameraIntrinsics, float], tuple[moderngl.VertexArray, moderngl.Buffer] | None] = {}
        # per airport: the asset files' stamps it was built from, and its GPU data
        self._airports: dict[Airport, tuple[tuple, _AirportGPU]] = {}

    def _screen(self, prog: moderngl.Program) -> None:
        self._fullscreen[id(prog)].render(moderngl.TRIANGLES, vertices=3)

    # -- resources -------------------------------------------------------------------------
    def _get_targets(self, w: int, h: int, samples: int) -> RenderTargets:
        key = (w, h, samples)
        if key not in self._targets:
            self._targets[key] = RenderTargets.create(self.ctx, w, h, samples)
        return self._targets[key]

    def _use_flat_programs(self, features: shaders.FlatFeatures) -> None:
        """Make the ground and pavement programs those compiled for ``features`` (compiled when
        first asked for: a run sees one or two weathers)."""
        for kind in ("ground", "pavement"):
            key = (kind, features)
            if key not in self._flat_programs:
                c = shaders.COMMON
                self._flat_programs[key] = self.ctx.program(
                    vertex_shader=c + shaders.FLAT_VS, fragment_shader=c + shaders.flat_fragment_shader(kind, features))
        self._ground = self._flat_programs[("ground", features)]
        self._pave = self._flat_programs[("pavement", features)]

    def _airport(self, airport: Airport) -> _AirportGPU:
        stamps = tuple(asset_stamp(a) for a in airport.assets)
        cached = self._airports.get(airport)
        if cached is not None and cached[0] == stamps:
            return cached[1]
        # load the assets first: a bad file fails before any GPU object is made
        asset_rows = [asset_solid_rows(a, airport.runway) for a in airport.assets]
        ctx = self.ctx
        fimg = _fields_image(replace(airport, terrain=None, imagery=None, imagery_runways=False))
        fields = ctx.texture(fimg.shape[1::-1], 4, fimg.tobytes())
        fields.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
        fields.build_mipmaps()
        g = GROUND_HALF_EXTENT_M
        gxy = np.array([[-g, -g], [g, -g], [g, g], [-g, g]])
        ground = FlatLayer(ctx, [(gxy, gxy)], surface_id=int(SurfaceId.GRASS))
        geo = build_geometry(airport)
        pavements = None
        if geo.pavements:
            pavements = FlatLayer(ctx, [(q.xy, q.local) for q in geo.pavements], [q.albedo for q in geo.pavements],
                              [int(q.surface_id) for q in geo.pavements])
        runways = []
        every = (*airport.other_runways, airport.runway)
        for k, rwy in enumerate(every):
            landing = k == len(airport.other_runways)
            tex = runway_texture(rwy, airport.seed + k, others=every[:k] + every[k + 1:])
            paint = ctx.texture((tex.rgba.shape[1], tex.rgba.shape[0]), 4, tex.rgba.tobytes())
            paint.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            paint.repeat_x = paint.repeat_y = False
            paint.build_mipmaps()
            q = runway_quad(rwy)
            runways.append(
                _Runway(
                    FlatLayer(ctx, [(q.xy, q.local)], surface_look(rwy.surface).albedo,
                          int(SurfaceId.RUNWAY if landing else SurfaceId.OTHER_RUNWAY)),
                    paint,
                    (tex.along_start_m, tex.along_end_m - tex.along_start_m, tex.width_m, 1.0),
                    rwy.surface,
                    rwy.width_m,
                    SurfaceId.MARKING if landing else SurfaceId.OTHER_RUNWAY,
                    paint_wear(rwy.surface, airport.seed + k),
                )
            )
        solids = None
        solid_rows = np.concatenate([geo.solids.astype("f4"), *asset_rows]) if asset_rows else geo.solids
        if len(solid_rows):
            vbo = ctx.buffer(solid_rows.astype("f4").tobytes())
            solids = ctx.vertex_array(self._solid, [(vbo, "3f 3f 3f 1f", "in_pos", "in_normal", "in_albedo", "in_id")])
        lights = light_ids = None
        if len(geo.lights):
            vbo = ctx.buffer(geo.lights.astype("f4").tobytes())
            layout = [(vbo, "3f 3f 4f 1f", "in_pos", "in_rgb", "in_dir", "in_papi_deg")]
            lights = ctx.vertex_array(self._light, layout)
            light_ids = ctx.vertex_array(self._light_id, layout)
        gpu = _AirportGPU(fields, ground, pavements, runways, solids, lights, len(geo.lights), light_ids,
                          self._terrain_gpu(airport, g))
        if cached is not None:
            _release(cached[1])  # an asset file changed: the old data is not drawn again
        self._airports[airport] = (stamps, gpu)
        return gpu

    def _nose_occluder(self, intrinsics: CameraIntrinsics, nose_top_deg: float) -> moderngl.VertexArray | None:
        """Quads over the canvas pixels the nose hides entirely (``camera.nose_hidden_canvas``):
        one per run of such pixels in a row, edges on pixel boundaries so that exactly those pixel
        centres (and samples) are covered. None when the nose hides nothing."""
        key = (intrinsics, float(nose_top_deg))
        if key not in self._hidden:
            mask = camera_model.nose_hidden_canvas(intrinsics, float(nose_top_deg))
            m = np.pad(mask, ((0, 0), (1, 1))).astype(np.int8)
            edges = np.diff(m, axis=1)  # +1 where a run starts, -1 one past its end
            rows, starts = np.nonzero(edges == 1)
            _, ends = np.nonzero(edges == -1)  # row-major: paired with the starts
            entry = None
            if len(rows):
                x0, x1, y0, y1 = starts, ends, rows, rows + 1
                quads = np.stack([x0, y0, x1, y0, x1, y1, x0, y0, x1, y1, x0, y1], axis=1).reshape(-1, 2)
                vbo = self.ctx.buffer(quads.astype("f4").tobytes())
                entry = (self.ctx.vertex_array(self._nose_occlude, [(vbo, "2f", "in_px")]), vbo)
            if len(self._hidden) >= 8:
                old = self._hidden.pop(next(iter(self._hidden)))
                for o in old or ():
                    o.release()
            self._hidden[key] = entry
        entry = self._hidden[key]
        return None if entry is None else entry[0]

    def _terrain_gpu(self, airport: Airport, half_extent_m: float) -> terrain.TerrainGPU | None:
        if not terrain.needs_terrain(airport):
            return None
        return terrain.build_terrain_gpu(self.ctx, airport, half_extent_m)

    def _terrain_program(self, photo: bool, near: bool, snow: bool, water: int, pixel_fog: bool) -> moderngl.Program:
        """The land's program (``terrain.fragment_shader``) with the orthophoto, the close-range
        detail, the snow cover, the water (0, 1, 2: ``terrain.fragment_shader``) and the per-pixel
        haze compiled in or out. Compiled when first asked for."""
        key = (photo, near, snow, water, pixel_fog)
        if key not in self._terrain:
            c = shaders.COMMON
            fs = terrain.fragment_shader(photo, near, snow, water, pixel_fog)
            self._terrain[key] = self.ctx.program(vertex_shader=c + terrain.TERRAIN_VS, fragment_shader=c + fs)
        return self._terrain[key]

    # -- drawing ---------------------------------------------------------------------------
    def _common_uniforms(
        self, prog: moderngl.Program, mvp: np.ndarray, pose: CameraPose, lit: Lighting, exposure: float
    ) -> None:
        _mat(prog, "u_mvp", mvp)
        _set(prog, "u_cam_pos", tuple(pose.position))
        _set(prog, "u_cam_fwd", tuple(pose.R[:, 2]))
        _set(prog, "u_sun_dir", tuple(lit.sun_dir))
        _set(prog, "u_sun_rgb", tuple(lit.sun_rgb))
        _set(prog, "u_sky_rgb", tuple(lit.sky_rgb))
        _set(prog, "u_zenith_rgb", tuple(lit.zenith_rgb))
        _set(prog, "u_horizon_rgb", tuple(lit.horizon_rgb))
        _set(prog, "u_fog_rgb", tuple(lit.fog_rgb))
        _set(prog, "u_beta", lit.beta_per_m)
        _set(prog, "u_sun_disc", lit.sun_disc)
        _set(prog, "u_haze_m", HAZE_LAYER_M)
        _set(prog, "u_exposure", exposure)
        sky_uniforms(prog, lit)

    def _draw_scene(
        self,
        gpu: _AirportGPU,
        fbo: moderngl.Framebuffer,
        mvp: np.ndarray,
        pose: CameraPose,
        intr: CameraIntrinsics,
        lit: Lighting,
        model: CameraModel,
        exposure: float,
        occlude: bool = False,
        hidden: moderngl.VertexArray | None = None,
    ) -> None:
        """The scene into ``fbo``. The flat layers skip what cannot be seen (see ``shaders``):
        pixels ``hidden`` by the nose (its occluder quads, or None) and, with ``occlude``, the
        layers under the landing runway."""
        ctx = self.ctx
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"
        sky, dome = (self._sky_clouds, self._dome_clouds) if lit.clouds is not None else (self._sky, self._dome)
        self._use_flat_programs(flat_features(lit))
        for p in (self._ground, self._pave, self._solid, sky, self._light, self._light_id, self._sun):
            self._common_uniforms(p, mvp, pose, lit, exposure)
        pv = self._pave
        for name, v in (("u_paint", 0), ("u_wetness", lit.wetness), ("u_snow_cover", lit.snow_cover),
                        ("u_taps", int(model.anisotropy)), ("u_flat_sun", 1.0)):
            _set(pv, name, v)
        # On terrain the sky goes first, under everything (no depth test, no depth written): the
        # ground is depth-tested anyway, and a sky drawn last pays llvmpipe's depth test over the
        # whole frame to show through what the ridges leave. Not with clouds: they are shaded per
        # pixel, and drawn last only where the sky shows.
        sky_first = gpu.terrain is not None and lit.clouds is None
        if sky_first:
            fbo.depth_mask = False
            fbo.use()  # (re)binding applies the mask
            dome.render()
            fbo.depth_mask = True
            fbo.use()
        if gpu.terrain is not None:
            self._draw_on_terrain(gpu, fbo, mvp, pose, lit, exposure, intr, hidden)
        elif not occlude and hidden is None:
            # painter's order, depth test 'always': ground, pavements, other runways, the landing runway
            self._draw_ground(gpu, lit)
            self._draw_pavements(gpu)
            for r in gpu.runways:
                self._draw_runway(r)
        else:
            self._draw_flat_layers_seen(gpu, fbo, mvp, intr, lit, occlude, hidden)
        if gpu.solids is not None:
            ctx.depth_func = "<"
            gpu.solids.render()
        ctx.depth_func = "<="
        if not sky_first:
            dome.render()
        self._draw_sun(lit, exposure)
        if lit.lights_on and gpu.lights is not None:
            self._draw_lights(gpu, fbo, intr, lit)

    def _draw_ground(self, gpu: _AirportGPU, lit: Lighting) -> None:
        gpu.fields.use(0)
        _set(self._ground, "u_fields", 0)
        _set(self._ground, "u_fields_extent", FIELDS_EXTENT_M)
        _set(self._ground, "u_snow_cover", lit.snow_cover)
        gpu.ground.render(self._ground)

    def _draw_pavements(self, gpu: _AirportGPU) -> None:
        pv = self._pave
        for name, v in (("u_paint_map", (0.0, 1.0, 1.0, 0.0)), ("u_wear", 0.0), ("u_grass_edge_m", 0.0),
                        ("u_unpaved", 0.0)):
            _set(pv, name, v)
        if gpu.pavements is not None:
            gpu.pavements.render(pv)

    def _draw_runway(self, r: _Runway) -> None:
        pv = self._pave
        r.paint.use(0)
        _set(pv, "u_paint_map", r.paint_map)
        look = surface_look(r.surface)
        _set(pv, "u_wear", r.wear)
        _set(pv, "u_paint_albedo", 0.72 - 0.2 * r.wear if look.paved else MARKER_ALBEDO)
        _set(pv, "u_grass_edge_m", 2.5 if r.surface == "grass-edge" else 0.0)
        _set(pv, "u_unpaved", 0.0 if look.paved else 1.0)
        _set(pv, "u_track_albedo", look.track_albedo)
        _set(pv, "u_paint_id", int(r.paint_id))
        r.layer.render(pv)

    def _draw_flat_layers_seen(self, gpu: _AirportGPU, fbo: moderngl.Framebuffer, mvp: np.ndarray,
                               intr: CameraIntrinsics, lit: Lighting, occlude: bool,
                               hidden: moderngl.VertexArray | None) -> None:
        """The flat layers' pixels as the painter's order gives them, shaded only where they are
        seen. The depth test '<' without depth writes passes everywhere but at the occluders' depth
        0, so the layers keep their painter's order among themselves. Colour is masked rather than
        a depth-only framebuffer bound: switching framebuffers makes llvmpipe flush the frame so far."""
        ctx = self.ctx
        colour_on = fbo.color_mask
        colour_off = (False,) * 4 if len(fbo.color_attachments) == 1 else ((False,) * 4,) * len(
            fbo.color_attachments)
        for p in (self._flat_depth, self._flat_occlude):
            _mat(p, "u_mvp", mvp)

        def state(colour: bool, depth_write: bool, func: str) -> None:
            fbo.color_mask = colour_on if colour else colour_off
            fbo.depth_mask = depth_write
            fbo.use()  # (re)binding applies the masks; the same framebuffer: no flush
            ctx.depth_func = func

        if hidden is not None:
            state(False, True, "1")
            _set(self._nose_occlude, "u_size", (float(intr.width), float(intr.height)))
            hidden.render()
        state(True, False, "<")
        if occlude:
            self._draw_runway(gpu.runways[-1])  # on top of the other flat layers: drawn first, they skip it
            state(False, True, "1")
            gpu.runways[-1].layer.render(self._flat_occlude)
            state(True, False, "<")
        self._draw_ground(gpu, lit)
        self._draw_pavements(gpu)
        for r in gpu.runways[:-1] if occlude else gpu.runways:
            self._draw_runway(r)
        # the depth the painter's order writes (the same vertices give the same depth)
        state(False, True, "1")
        for layer in _layers(gpu):
            layer.render(self._flat_depth)
        state(True, True, "1")

    def _draw_on_terrain(self, gpu: _AirportGPU, fbo: moderngl.Framebuffer, mvp: np.ndarray, pose: CameraPose,
                         lit: Lighting, exposure: float, intr: CameraIntrinsics,
                         hidden: moderngl.VertexArray | None) -> None:
        """The terrain as a depth-tested solid, then the flat layers over it in painter's order
        ('<=' with a polygon offset, no depth writes; see ``scenes.terrain``)."""
        ctx, t = self.ctx, gpu.terrain
        n = len(fbo.color_attachments)

        def colour(*on: bool) -> None:  # one flag per attachment (colour, ids, depth); rebinding applies it
            masks = tuple((flag,) * 4 for flag in on[:n])
            fbo.color_mask = masks[0] if n == 1 else masks
            fbo.use()

        if hidden is not None:  # the nose's pixels: depth 0 first, so the terrain skips them
            ctx.depth_func = "1"
            _set(self._nose_occlude, "u_size", (float(intr.width), float(intr.height)))
            colour(False, False, False)
            hidden.render()
            colour(True, True, True)
        gpu.fields.use(0)
        t.light_for(lit.sun_dir)
        _set(self._pave, "u_flat_sun", t.flat_sun)
        if t.water_blocks is not None:  # the water reflects the sky from its map (texture unit 3)
            if self._sky_map is None:
                self._sky_map = SkyMap(ctx, shaders.COMMON)
            self._sky_map.update(lit, lambda p: self._common_uniforms(p, mvp, pose, lit, exposure))
            self._sky_map.texture.use(3)
            colour(*(True,) * n)  # the map's pass bound its own framebuffer
            ctx.enable(moderngl.DEPTH_TEST)
        photo, snow, ready = t.photo is not None, flat_features(lit).snow, set()

        def program(near: bool, water: int, pixel_fog: bool) -> moderngl.Program:
            prog = self._terrain_program(photo, near, snow, water, pixel_fog)
            if prog.glo not in ready:  # this frame's uniforms, once per program
                self._common_uniforms(prog, mvp, pose, lit, exposure)
                for name, v in (("u_fields", 0), ("u_fields_extent", FIELDS_EXTENT_M),
                                ("u_snow_cover", lit.snow_cover)):
                    _set(prog, name, v)
                terrain.set_terrain_uniforms(prog, t, _set)
                ready.add(prog.glo)
            return prog

        ctx.depth_func = "<"
        terrain.draw_terrain(ctx, t, mvp, pose.position, program, max(intr.fx, intr.fy), lit.beta_per_m)
        if t.imagery_runways and n == 1:  # the photo's own runways show, and no ids are drawn
            return
        fbo.depth_mask = False
        colour(not t.imagery_runways, True, True)  # with imagery_runways: only the flat layers' ids and depth
        ctx.depth_func = "<="
        ctx.polygon_offset = terrain.FLAT_OFFSET
        self._draw_pavements(gpu)
        for r in gpu.runways:
            self._draw_runway(r)
        ctx.polygon_offset = (0.0, 0.0)
        fbo.depth_mask = True
        colour(True, True, True)

    def _draw_lights(self, gpu: _AirportGPU, fbo: moderngl.Framebuffer, intr: CameraIntrinsics, lit: Lighting) -> None:
        """The lamps as additive point sprites over everything, behind what is nearer."""
        ctx = self.ctx
        ctx.depth_func = "<"
        fbo.depth_mask = False
        ctx.enable(moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        for p in (self._light, self._light_id):
            _set(p, "u_fy", float(intr.fy))
            _set(p, "u_gain", lit.light_gain)
            _set(p, "u_glow_px", intr.fy / 60.0)  # about 1° at most
        _set(self._light_id, "u_id_pass", True)
        n = len(fbo.color_attachments)
        mask = fbo.color_mask
        if n > 1:  # the glow adds to the radiance only: ids and depth keep the surface under it
            fbo.color_mask = ((True,) * 4,) + ((False,) * 4,) * (n - 1)
            fbo.use()
        gpu.lights.render(moderngl.POINTS)
        ctx.disable(moderngl.BLEND)
        if n > 1 and gpu.light_ids is not None:
            fbo.color_mask = ((False,) * 4, (True,) * 4) + ((False,) * 4,) * (n - 2)
            fbo.use()
            gpu.light_ids.render(moderngl.POINTS)
        if n > 1:
            fbo.color_mask = mask
            fbo.use()
        fbo.depth_mask = True

    def _draw_sun(self, lit: Lighting, exposure: float) -> None:
        """The sun's disc and aureole, additively over the sky (the depth test hides it behind
        anything nearer than the far plane)."""
        trans = math.exp(-lit.beta_per_m * HAZE_LAYER_M / max(lit.sun_dir[2], 0.004))
        k = lit.sun_disc * trans
        if k < 1e-3:
            return
        d = lit.sun_dir
        right = np.cross(d, [0.0, 0.0, 1.0])
        right = right / max(np.linalg.norm(right), 1e-9) if np.linalg.norm(right) > 1e-6 else np.array([1.0, 0, 0])
        up = np.cross(right, d)
        _set(self._sun, "u_right", tuple(right))
        _set(self._sun, "u_up", tuple(up))
        _set(self._sun, "u_half_angle", math.radians(3.0))
        _set(self._sun, "u_disc_rgb", tuple(float(v) for v in lit.sun_rgb * 40.0 * k * exposure))
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        self._sun_quad.render()
        self.ctx.disable(moderngl.BLEND)

    def _sprites(self, data: np.ndarray, mode: int, rgb: tuple[float, float, float], w: int, h: int) -> None:
        if not len(data):
            return
        vbo = self.ctx.buffer(data.astype("f4").tobytes())
        vao = self.ctx.vertex_array(self._sprite, [(vbo, "2f 1f 1f", "in_px", "in_size", "in_alpha")])
        _set(self._sprite, "u_size", (float(w), float(h)))
        _set(self._sprite, "u_rgb", rgb)
        _set(self._sprite, "u_points", int(mode == moderngl.POINTS))
        vao.render(mode)
        vao.release()
        vbo.release()

    def _overlays(
        self,
        t: RenderTargets,
        w: int,
        h: int,
        lit: Lighting,
        weather: Weather,
        pose: CameraPose,
        intr: CameraIntrinsics,
        exposure: float,
        seed: int,
        *,
        dry_lens: bool = False,
    ) -> None:
        """Lens drops, rain, snow and glare, on the single-sampled colour target."""
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST)
        # behind a windscreen the lens stays dry: the water is on the glass (scenes.windscreen)
        drops = lens_drops(w, h, 0.0 if dry_lens else weather.rain, weather.seed)
        if len(drops):
            ctx.copy_framebuffer(t.drop_src, t.final_colour)
            t.final_colour.use()
            t.drop_src_tex.use(0)
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], "f4")
            inst = np.repeat(drops, 6, axis=0)
            data = np.column_stack([np.tile(corners, (len(drops), 1)), inst]).astype("f4")
            vbo = ctx.buffer(data.tobytes())
            vao = ctx.vertex_array(self._drop, [(vbo, "2f 3f", "in_corner", "in_drop")])
            _set(self._drop, "u_scene", 0)
            _set(self._drop, "u_size", (float(w), float(h)))
            vao.render()
            vao.release()
            vbo.release()
        t.final_colour.use()
        ctx.enable(moderngl.BLEND | moderngl.PROGRAM_POINT_SIZE)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        fog_seen = np.clip(lit.fog_rgb * exposure, 0, 1) ** (1 / 2.2)
        if weather.rain > 0:
            _set(self._veil, "u_rgba", (*fog_seen, 0.12 * weather.rain))  # contrast loss
            self._screen(self._veil)
            streak = tuple(float(v) for v in np.clip(fog_seen * 1.25 + 0.08, 0, 1))
            self._sprites(rain_streaks(w, h, weather.rain, seed), moderngl.LINES, streak, w, h)
        if weather.snow > 0:
            flake = tuple(float(v) for v in np.clip(np.maximum(fog_seen, 0.75), 0, 1))
            self._sprites(snowflakes(w, h, weather.snow, seed), moderngl.POINTS, flake, w, h)
        glare, sun_px = glare_of(lit, pose, intr)
        if glare != (0.0, 0.0, 0.0):
            rects = glare_rects(glare, sun_px, lit.veil, w, h) if self.glare_crop else ((0, 0, w, h),) * 2
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            for prog, rect in zip((self._halo, self._glare), rects, strict=True):
                if rect is None:
                    continue
                for name, v in (("u_glare_rgb", glare), ("u_sun_px", sun_px), ("u_width", float(w)),
                                ("u_veil", lit.veil), ("u_rect_px", tuple(float(v) for v in rect)),
                                ("u_size", (float(w), float(h)))):
                    _set(prog, name, v)
                if prog is self._halo:
                    self._halo_grid.render(moderngl.TRIANGLES)
                else:
                    self._fullscreen[id(self._glare)].render(moderngl.TRIANGLE_STRIP, vertices=4)
        ctx.disable(moderngl.BLEND)

    def exposure_for(self, pose: CameraPose, intrinsics: CameraIntrinsics, weather: Weather) -> float:
        """The exposure ``draw`` uses: auto (metering model) or fixed, times ``weather.exposure``."""
        lit = lighting(weather)
        if weather.auto_exposure:
            base = auto_exposure(lit, pose.R[:, 2], float(pose.position[2]), intrinsics.vfov_deg)
        else:
            base = lit.base_exposure
        return base * weather.exposure

    def draw(
        self,
        airport: Airport,
        pose: CameraPose,
        intrinsics: CameraIntrinsics,
        weather: Weather | None = None,
        model: CameraModel | None = None,
        *,
        ids: bool = False,
        depth: bool = False,
        seed: int = 0,
    ) -> Frame:
        """Render one frame.

        ``seed`` drives what changes from frame to frame (rain streaks, snowflakes, sensor
        noise); the airport's and the weather's own seeds drive what persists. The same
        arguments give the same bytes.
        """
        weather, model = _checked_inputs(airport, pose, intrinsics, weather, model)
        # Several renderers (each its own EGL context) can live in one process: make ours current
        # before touching GL, or the draw lands in whichever context was made current last.
        self.ctx.__enter__()
        intrinsics = intrinsics.scaled(model.supersample)  # the scene is drawn on the fine sensor
        canvas = camera_model.render_canvas(intrinsics)
        intr = canvas.intrinsics
        w, h, samples = intr.width, intr.height, model.msaa_samples
        lit = sun_behind_clouds(lighting(weather), pose)
        exposure = self.exposure_for(pose, intr, weather)
        gpu = self._airport(airport)
        t = self._get_targets(w, h, samples)
        mvp = gl_projection(intr) @ camera_from_world(pose)
        want_idd = ids or depth
        # Pixels the nose covers entirely are not shaded, unless lens drops refract the scene
        # around them into the image.
        hidden = None
        lens_rain = 0.0 if model.windscreen else weather.rain
        if self.occlusion and model.mount == "nose" and not len(lens_drops(w, h, lens_rain, weather.seed)):
            hidden = self._nose_occluder(intrinsics, model.nose_top_deg)
        self._draw_scene(gpu, t.scene_full if want_idd else t.scene_colour, mvp, pose, intr, lit, model, exposure,
                         self.occlusion, hidden)
        if samples:
            self._resolve_msaa(t, samples, want_idd)
        self._overlays(t, w, h, lit, weather, pose, intr, exposure, seed, dry_lens=model.windscreen)
        frame = self._read_back(t, ids, depth, samples, lit, weather, exposure)
        return camera_model.apply_image_model(frame, intrinsics, canvas, model, seed, inplace=True,
                                              rain=weather.rain, weather_seed=weather.seed)

    def _resolve_msaa(self, t: RenderTargets, samples: int, want_idd: bool) -> None:
        """Colour by a framebuffer copy; ids and depth by our resolve shader (nearest sample)."""
        self.ctx.copy_framebuffer(t.final_colour, t.scene_colour)
        if want_idd:
            self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
            t.final_idd.use()
            t.scene_textures[1].use(1)
            t.scene_textures[2].use(2)
            _set(self._resolve, "u_ids", 1)
            _set(self._resolve, "u_depth", 2)
            _set(self._resolve, "u_samples", samples)
            self._screen(self._resolve)

    def _read_back(self, t: RenderTargets, ids: bool, depth: bool, samples: int, lit: Lighting, weather: Weather,
                   exposure: float) -> Frame:
        """The frame's colour (and ids, depth) read from the GPU, before the camera's image model."""
        rgb, frame_ids, frame_depth = t.read(ids, depth)
        grey = 0.06 if weather.is_dark else float(np.clip(
            0.35 + 0.5 * exposure * float(lit.sky_rgb.mean() + lit.sun_rgb.mean() * max(lit.sun_dir[2], 0)), 0.1, 0.95))
        return Frame(rgb, frame_ids, frame_depth,
                     {"samples": samples, "lights_on": lit.lights_on, "exposure": exposure, "airframe_grey": grey})

    def close(self) -> None:
        self.ctx.release()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@lru_cache(maxsize=4)
def _fields_image(airport: Airport) -> np.ndarray:
    """The fields texture of an airport without its terrain and imagery (they do not change the
    fields): airports that differ only in their ground share one, built once."""
    return fields_texture(airport)


def _layers(gpu: _AirportGPU) -> list[FlatLayer]:
    """The flat layers in painter's order: ground, pavements, runways (the landing one last)."""
    return [gpu.ground, *([gpu.pavements] if gpu.pavements is not None else []), *(r.layer for r in gpu.runways)]


def _release(gpu: _AirportGPU) -> None:
    """Free an airport's textures, vertex arrays and the flat layers' buffers (the solids' and
    lamps' vertex buffers stay with the context until it is released)."""
    for layer in _layers(gpu):
        layer.release()
    if gpu.terrain is not None:
        gpu.terrain.release()
    objs = [gpu.fields, gpu.solids, gpu.lights, gpu.light_ids, *(r.paint for r in gpu.runways)]
    for o in objs:
        if o is None:
            continue
        index = getattr(o, "index_buffer", None)
        o.release()
        if index is not None:
            index.release()
