"""The sky and the sun as the GL passes take them: the physical sky and the cloud layer
(uniforms), the sun dimmed by the cloud in front of it, the sky dome's geometry and the sun's
glare in the image. Kept apart from the renderer so its edits stay a few call sites."""

from __future__ import annotations

import math
from dataclasses import replace

import moderngl
import numpy as np

from scenes.post_shaders import FULLSCREEN_VS
from scenes.sky import cloud_density_towards
from scenes.types import CameraIntrinsics, CameraPose
from scenes.weather import HAZE_LAYER_M, Lighting


def _put(prog: moderngl.Program, name: str, value) -> None:
    members = getattr(prog, "_members", None)
    u = members.get(name) if members is not None else (prog[name] if name in prog else None)
    if u is not None:
        u.value = value


def sky_uniforms(prog: moderngl.Program, lit: Lighting) -> None:
    """Sky-model and cloud uniforms (unused ones are optimised away and skipped)."""
    _put(prog, "u_sky_model", int(lit.sky_model))
    if lit.sky_model:
        _put(prog, "u_perez", [tuple(float(v) for v in row) for row in lit.perez])
        _put(prog, "u_sky_zen", tuple(float(v) for v in lit.sky_zen))
        _put(prog, "u_sky_sun", tuple(float(v) for v in lit.sky_sun))
        _put(prog, "u_sky_floor", tuple(float(v) for v in lit.sky_floor))
        _put(prog, "u_overcast", float(lit.sky_overcast))
        _put(prog, "u_sky_beta", float(lit.sky_beta))
    c = lit.clouds
    _put(prog, "u_cloud_cover", 0.0 if c is None else float(c.cover))
    if c is not None:
        _put(prog, "u_cloud_soft", float(c.softness))
        _put(prog, "u_cloud_base", float(c.base_m))
        _put(prog, "u_cloud_scale", float(c.scale_m))
        _put(prog, "u_cloud_dark", float(c.darkness))
        _put(prog, "u_cloud_offset", tuple(float(v) for v in lit.cloud_offset))


def sun_behind_clouds(lit: Lighting, pose: CameraPose) -> Lighting:
    """The lighting with the sun's disc (and so its glare) dimmed by the cloud the camera sees it
    through; unchanged with no clouds."""
    if lit.clouds is None:
        return lit
    dens = cloud_density_towards(pose.position, np.asarray(lit.sun_dir), lit.clouds, lit.cloud_offset)
    if dens <= 0.0:
        return lit
    return replace(lit, sun_disc=lit.sun_disc * (1.0 - lit.clouds.darkness * dens))


def sky_dome(n_az: int = 64, n_el: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (N, 3) float32 and triangle indices of the sky dome, from 12° below the
    horizon to the zenith, rings crowded towards the horizon."""
    el = -12.0 + 102.0 * np.linspace(0.0, 1.0, n_el) ** 2.2
    el = np.sort(np.concatenate([el, [-0.5, 0.0, 0.25, 0.5, 1.0]]))
    az = np.linspace(0.0, 2 * np.pi, n_az + 1)
    e, a = np.meshgrid(np.radians(el), az, indexing="ij")
    dirs = np.stack([np.cos(e) * np.sin(a), np.cos(e) * np.cos(a), np.sin(e)], axis=-1).reshape(-1, 3)
    n_ring = n_az + 1
    idx = []
    for i in range(len(el) - 1):
        for j in range(n_az):
            p, q = i * n_ring + j, (i + 1) * n_ring + j
            idx += [p, p + 1, q + 1, p, q + 1, q]
    return dirs.astype("f4"), np.array(idx, "i4")


def glare_of(
    lit: Lighting, pose: CameraPose, intr: CameraIntrinsics
) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """Glare colour and the sun's pixel position; none when the sun is behind or far off-frame."""
    d_cam = pose.R.T @ lit.sun_dir
    if d_cam[2] <= 0.05 or lit.sun_disc <= 0.0 or lit.sun_dir[2] < -0.01:
        return (0.0, 0.0, 0.0), (0.0, 0.0)
    u = intr.fx * d_cam[0] / d_cam[2] + intr.cx
    v = intr.fy * d_cam[1] / d_cam[2] + intr.cy
    # the haze the sun is seen through (same law as the sky), and how far off-frame it is
    trans = math.exp(-lit.beta_per_m * HAZE_LAYER_M / max(lit.sun_dir[2], 0.004))
    off = max(0.0, -u, u - intr.width, -v, v - intr.height) / intr.width
    k = lit.sun_disc * trans * math.exp(-off * 6.0)
    if k < 0.02:
        return (0.0, 0.0, 0.0), (0.0, 0.0)
    rgb = lit.sun_rgb / max(float(lit.sun_rgb.max()), 1e-6) * k
    return (float(rgb[0]), float(rgb[1]), float(rgb[2])), (float(u), float(v))


# Below half an 8-bit step the additive glare rounds to nothing in the RGBA8 target: each part of
# the glare is drawn only over the pixels where its bound reaches this (the rest of the frame is
# byte for byte as if it had been drawn everywhere).
GLARE_VISIBLE = 0.49 / 255.0


def halo_bound(r: float, k: float, veil: float) -> float:
    """``post_shaders.GLARE_HALO_VS`` at ``r`` frame widths from the sun, for glare of peak channel ``k``."""
    return k * (0.10 / (1.0 + r * r / 0.04) + 0.03 + veil)


def core_bound(r: float, k: float) -> float:
    """An upper bound of ``post_shaders.GLARE_CORE_FS`` at ``r``: its six-ray star at full
    strength (it is at most 1)."""
    return k * (0.5 / (1.0 + r * r / 0.000225) + 0.25 * math.exp(-9.0 * r))


def _reach_rect(bound, sun_px: tuple[float, float], width: int, height: int) -> tuple[int, int, int, int] | None:
    """The pixel rectangle (x0, y0, x1, y1; x1, y1 exclusive) outside which ``bound(r)`` (falling
    with ``r``, in frame widths) is below ``GLARE_VISIBLE``; None when it is nowhere above it."""
    if bound(0.0) < GLARE_VISIBLE:
        return None
    if bound(1e9) >= GLARE_VISIBLE:
        return 0, 0, width, height
    lo, hi = 0.0, 1.0
    while bound(hi) >= GLARE_VISIBLE:
        hi *= 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if bound(mid) >= GLARE_VISIBLE else (lo, mid)
    reach = hi * width + 1.0  # pixels, with a pixel's margin
    x0, y0 = max(0, math.floor(sun_px[0] - reach)), max(0, math.floor(sun_px[1] - reach))
    x1, y1 = min(width, math.ceil(sun_px[0] + reach) + 1), min(height, math.ceil(sun_px[1] + reach) + 1)
    if x0 >= x1 or y0 >= y1:
        return None
    return x0, y0, x1, y1


def glare_rects(glare_rgb: tuple[float, float, float], sun_px: tuple[float, float], veil: float,
                width: int, height: int) -> tuple[tuple[int, int, int, int] | None, tuple[int, int, int, int] | None]:
    """The rectangles (x0, y0, x1, y1; row 0 at the top) of the glare's halo-and-veil part and of
    its core-and-star part outside which each adds nothing to the image (None: nowhere). A sun
    above the frame on a clear day lifts no pixel by half a step: nothing is drawn for it."""
    k = max(glare_rgb)
    if k <= 0.0:
        return None, None
    return (_reach_rect(lambda r: halo_bound(r, k, veil), sun_px, width, height),
            _reach_rect(lambda r: core_bound(r, k), sun_px, width, height))


# The sky's radiance over the upper hemisphere in a small texture, for what reflects the sky per
# pixel (the water): ``shaders.sky_radiance`` costs llvmpipe as much per pixel as the whole land
# shader (the physical sky's exponentials and arccosine), and it does not change during a run.
# Directions are mapped stereographically from the nadir, (x, y) / (1 + z): the horizon is the
# unit circle, where a texel spans SKY_MAP_SIZE / 2 parts of a radian (about 0.45 degrees).
SKY_MAP_SIZE = 256
SKY_MAP_GLSL = """
uniform sampler2D u_sky_map;
vec3 sky_map(vec3 d) {         // d: a unit direction with d.z >= 0
    return texture(u_sky_map, d.xy / (1.0 + d.z) * 0.5 + 0.5).rgb;
}
"""
SKY_MAP_FS = """
uniform vec2 u_map_size;
layout(location = 0) out vec4 o_sky;
void main() {
    vec2 p = gl_FragCoord.xy / u_map_size * 2.0 - 1.0;
    float r2 = dot(p, p);
    if (r2 > 1.0) { p /= sqrt(r2); r2 = 1.0; }   // beyond the horizon circle: the horizon
    o_sky = vec4(sky_radiance(vec3(2.0 * p, 1.0 - r2) / (1.0 + r2)), 1.0);
}
"""



class SkyMap:
    """``SKY_MAP_SIZE``² RGBA16F texture of ``sky_radiance`` (see above), redrawn only when the
    lighting it depends on changes (``update``)."""

    def __init__(self, ctx: moderngl.Context, common_glsl: str) -> None:
        self.ctx = ctx
        self.prog = ctx.program(vertex_shader=FULLSCREEN_VS, fragment_shader=common_glsl + SKY_MAP_FS)
        self.texture = ctx.texture((SKY_MAP_SIZE, SKY_MAP_SIZE), 4, dtype="f2")
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.texture.repeat_x = self.texture.repeat_y = False
        self.fbo = ctx.framebuffer(color_attachments=[self.texture])
        self.vao = ctx.vertex_array(self.prog, [])
        self.key: tuple | None = None

    @staticmethod
    def lighting_key(lit: Lighting) -> tuple:
        parts = [lit.sun_dir, lit.sun_rgb, lit.sky_rgb, lit.zenith_rgb, lit.horizon_rgb, lit.fog_rgb,
                 [lit.beta_per_m, lit.sun_disc, lit.sky_model]]
        if lit.sky_model:
            parts += [np.ravel(lit.perez), lit.sky_zen, lit.sky_sun, lit.sky_floor, [lit.sky_overcast, lit.sky_beta]]
        return tuple(float(v) for part in parts for v in np.ravel(part))

    def update(self, lit: Lighting, set_uniforms) -> None:
        """Redraw for ``lit`` unless it is the lighting last drawn; ``set_uniforms(prog)`` sets
        the sky's uniforms (the renderer's common ones). Leaves the map's framebuffer bound."""
        key = self.lighting_key(lit)
        if key == self.key:
            return
        set_uniforms(self.prog)
        _put(self.prog, "u_map_size", (float(SKY_MAP_SIZE), float(SKY_MAP_SIZE)))
        self.fbo.use()
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        self.key = key

    def release(self) -> None:
        for o in (self.vao, self.fbo, self.texture, self.prog):
            o.release()
