"""GLSL 3.30 sources. Kept as Python strings so the package needs no data files.

Every scene shader writes three outputs from one draw: the display colour (exposed and
sRGB-encoded), the surface id (``scenes.types.SurfaceId``) and the camera depth in metres.

Written for llvmpipe, where one trilinear texture fetch costs about as much as the rest of a
fragment: the ground takes one fetch plus a little arithmetic noise near the camera, the sky
none, and exposure and encoding happen here rather than in a separate full-screen pass.

Fragments whose colour cannot reach the image are not shaded, and no shader tests for that
(a discard does not spare llvmpipe the shading): the renderer writes depth 0 where the image
model paints the aircraft's nose over everything (``NOSE_VS``) and, once the landing runway is
drawn, over the runway (``OCCLUDE_FS``), and draws the flat layers with the depth test '<' and
no depth writes, so llvmpipe's early depth test drops those fragments before their shader runs;
a depth-only pass (``DEPTH_ONLY_FS``) then writes the depth the layers give in painter's order.
Every visible pixel, id and depth stays as it was.
"""

from dataclasses import dataclass

COMMON = """
#version 330
uniform mat4 u_mvp;            // clip from ENU
uniform vec3 u_cam_pos;        // ENU
uniform vec3 u_cam_fwd;        // ENU, optical axis
uniform vec3 u_sun_dir;
uniform vec3 u_sun_rgb;
uniform vec3 u_sky_rgb;
uniform vec3 u_zenith_rgb;
uniform vec3 u_horizon_rgb;
uniform vec3 u_fog_rgb;
uniform float u_beta;
uniform float u_sun_disc;
uniform float u_haze_m;
uniform float u_exposure;
// physical sky (scenes.sky): u_sky_model 1 = Preetham, with the Perez coefficients A..E for
// (Y, x, y), the zenith's Yxy over F(0, θs) (luminance in renderer units), the sun for the model
uniform int u_sky_model;
uniform vec3 u_perez[5];
uniform vec3 u_sky_zen;
uniform vec3 u_sky_sun;
uniform vec3 u_sky_floor;      // night-sky radiance under the model
uniform float u_overcast;
uniform float u_sky_beta;      // extinction of the sky's haze path beyond the model's own
// the cloud layer (scenes.sky.cloud_density): cover 0 = none
uniform float u_cloud_cover;
uniform float u_cloud_soft;
uniform float u_cloud_base;
uniform float u_cloud_scale;
uniform float u_cloud_dark;
uniform vec2 u_cloud_offset;

float value_noise(vec2 x);

vec3 preetham(vec3 d) {
    float ct = max(d.z, 0.02);
    float g = acos(clamp(dot(d, u_sky_sun), -1.0, 1.0));
    float cg = cos(g);
    vec3 F = (1.0 + u_perez[0] * exp(u_perez[1] / ct))
           * (1.0 + u_perez[2] * exp(u_perez[3] * g) + u_perez[4] * cg * cg);
    vec3 yxy = u_sky_zen * F;
    float y = max(yxy.z, 1e-6);
    vec3 xyz = vec3(yxy.y / y * yxy.x, yxy.x, (1.0 - yxy.y - yxy.z) / y * yxy.x);
    vec3 rgb = vec3(dot(vec3(3.2406, -1.5372, -0.4986), xyz), dot(vec3(-0.9689, 1.8758, 0.0415), xyz),
                    dot(vec3(0.0557, -0.2040, 1.0570), xyz));
    return max(rgb, 0.0) + u_sky_floor;
}

vec3 sky_radiance(vec3 d) {
    float e = d.z;
    float h = 1.0 - clamp(e, 0.0, 1.0);
    float h2 = h * h;
    vec3 c = mix(u_zenith_rgb, u_horizon_rgb, h2 * h2 * h);
    if (u_sky_model == 1) {
        c = mix(preetham(d), c, u_overcast);   // the model's clear sky, greyed by the overcast
    } else {
        float mu = max(dot(d, u_sun_dir), 0.0);
        float m2 = mu * mu, m4 = m2 * m2, m8 = m4 * m4, m16 = m8 * m8, m64 = m16 * m16 * m16 * m16;
        c += u_sun_rgb * (u_sun_disc * (0.10 * m8 * m4 + 0.25 * m64 * m64));
    }
    float path = u_haze_m / max(e, 0.004);
    // the physical sky already holds the haze of its turbidity: only fog beyond it veils it
    float beta = (u_sky_model == 1) ? u_sky_beta : u_beta;
    return mix(u_fog_rgb, c, exp(-beta * path));
}

float cloud_density(vec2 xy) {
    vec2 q = xy / u_cloud_scale + u_cloud_offset;
    float n = 0.5 * value_noise(q) + 0.3 * value_noise(q * 2.03 + 17.0) + 0.2 * value_noise(q * 4.01 + 41.0);
    float lo = 1.0 - u_cloud_cover;
    return smoothstep(lo - u_cloud_soft, lo + u_cloud_soft, n);
}

// The share of the sun that reaches a ground point through the cloud layer (1 with no clouds).
float cloud_shadow(vec3 p) {
    if (u_cloud_cover <= 0.0 || u_sun_dir.z <= 0.02) return 1.0;
    vec2 q = p.xy + u_sun_dir.xy * ((u_cloud_base - p.z) / u_sun_dir.z);
    return 1.0 - u_cloud_dark * cloud_density(q);
}

// Koschmieder: transmittance exp(-beta d), in-scattering towards the fog radiance, a little
// brighter towards the sun (forward scattering), as in real haze.
vec3 apply_fog(vec3 radiance, vec3 to_point, float d) {
    float T = exp(-u_beta * d);
    float mu = max(dot(to_point, u_sun_dir) / d, 0.0);
    float m2 = mu * mu, m4 = m2 * m2;
    vec3 fog = u_fog_rgb + u_sun_rgb * (u_sun_disc * 0.15 * m4 * m4);
    return radiance * T + fog * (1.0 - T);
}

// Exposure, a soft shoulder above 0.8 (linear below, so photometric tests stay exact), and
// sRGB encoding by a three-root approximation (within 0.5 % of the exact curve).
vec3 encode(vec3 c) {
    c *= u_exposure;
    vec3 over = max(c - 0.8, 0.0);
    c = min(c, 0.8) + 0.2 * over / (over + 0.2);
    vec3 s1 = sqrt(c), s2 = sqrt(s1), s3 = sqrt(s2);
    return clamp(0.585122381 * s1 + 0.783140355 * s2 - 0.368262736 * s3, 0.0, 1.0);
}

// Value noise from an integer hash, for close-range detail without a texture fetch.
float hash(ivec2 p) {
    uint h = uint(p.x) * 0x8da6b343u ^ uint(p.y) * 0xd8163841u;
    h ^= h >> 13; h *= 0x5bd1e995u; h ^= h >> 15;
    return float(h & 0xffffu) / 65535.0;
}
float value_noise(vec2 x) {
    vec2 i = floor(x), f = x - i;
    vec2 u = f * f * (3.0 - 2.0 * f);
    ivec2 p = ivec2(i);
    return mix(mix(hash(p), hash(p + ivec2(1, 0)), u.x),
               mix(hash(p + ivec2(0, 1)), hash(p + ivec2(1, 1)), u.x), u.y);
}
"""

SCENE_OUTPUTS = """
layout(location = 0) out vec4 o_rgb;
layout(location = 1) out uint o_id;
layout(location = 2) out float o_depth;
"""

# The flat layers carry their albedo and surface id per vertex, so all the taxiways, aprons,
# shoulders and pads are one draw (a large airport has ~80 of them, each draw costs llvmpipe
# its own setup).
FLAT_VS = """
in vec2 in_xy;        // ENU x, y (z = 0)
in vec2 in_local;     // runway frame (along, right)
in vec3 in_albedo;
in float in_id;       // scenes.types.SurfaceId
out vec3 v_world;
out vec2 v_local;
flat out vec3 v_albedo;
flat out uint v_id;
void main() {
    v_world = vec3(in_xy, 0.0);
    v_local = in_local;
    v_albedo = in_albedo;
    v_id = uint(in_id + 0.5);
    gl_Position = u_mvp * vec4(v_world, 1.0);
}
"""

GROUND_FS = (
    SCENE_OUTPUTS
    + """
in vec3 v_world;
in vec2 v_local;
uniform sampler2D u_fields;
uniform float u_fields_extent;
uniform float u_snow_cover;
void main() {
    vec2 uv = v_world.xy / u_fields_extent + 0.5;
    uv = 1.0 - abs(mod(uv, 2.0) - 1.0);              // mirror beyond the texture
    vec4 f = texture(u_fields, uv);                   // rgb albedo, a: texel-scale variation
    vec3 albedo = f.rgb;
    vec3 v = v_world - u_cam_pos;
    float d = length(v);
    if (d < 900.0) {                                   // grass detail where it can be seen
        float n = value_noise(v_world.xy * 0.45) * 0.6 + value_noise(v_world.xy * 0.11) * 0.4;
        albedo *= mix(0.72 + 0.56 * n, 1.0, smoothstep(400.0, 900.0, d));
    }
#if SNOW
    float snow = smoothstep(1.0 - u_snow_cover, 1.0 - u_snow_cover + 0.25, f.a);
    albedo = mix(albedo, vec3(0.80, 0.82, 0.86), snow * step(0.001, u_snow_cover));
#endif
    vec3 L = albedo * (u_sun_rgb * (max(u_sun_dir.z, 0.0) * SUN_SEEN(v_world)) + u_sky_rgb);
    o_rgb = vec4(encode(apply_fog(L, v, d)), 1.0);
    o_id = 1u;
    o_depth = dot(v, u_cam_fwd);
}
"""
)

# Pavement: runways (with their paint texture), taxiways and the apron. Paint is filtered with a
# few taps along the longer axis of the pixel footprint at the LOD of the shorter one: a cheap
# anisotropic filter, so threshold stripes stay crisp at grazing angles instead of going grey.
PAVEMENT_FS = (
    SCENE_OUTPUTS
    + """
in vec3 v_world;
in vec2 v_local;
flat in vec3 v_albedo;
flat in uint v_id;
uniform sampler2D u_paint;       // R paint, G rubber (tracks), B joints/patches/cracks (edge markers), A stain
uniform vec4 u_paint_map;        // along start, along length, width, has paint (0/1)
uniform float u_paint_albedo;
uniform float u_wear;            // 0..1 paint wear (worn variants)
uniform float u_wetness;
uniform float u_snow_cover;
uniform float u_grass_edge_m;    // grass creeping over the edges (the grass-edge variant)
uniform float u_unpaved;         // 1: grass, gravel or dirt (the texture's G and B read differently)
uniform vec3 u_track_albedo;     // unpaved: the colour of the wheel tracks
uniform int u_taps;              // anisotropic taps, 1 = plain trilinear
uniform uint u_paint_id;
uniform float u_flat_sun;        // the share of the sun the airfield sees over the terrain (1 without)

vec4 sample_paint(vec2 uv) {
    if (u_taps <= 1) return texture(u_paint, uv);
    vec2 size = vec2(textureSize(u_paint, 0));
    vec2 gx = dFdx(uv), gy = dFdy(uv);
    float lx = length(gx * size), ly = length(gy * size);
    vec2 major = lx > ly ? gx : gy;
    float lmaj = max(lx, ly), lmin = max(min(lx, ly), 1e-4);
    float n = clamp(ceil(lmaj / lmin), 1.0, float(u_taps));
    float lod = log2(max(lmaj / n, lmin));
    vec4 acc = vec4(0.0);
    for (int i = 0; i < u_taps; i++) {
        if (float(i) >= n) break;
        acc += textureLod(u_paint, uv + major * ((float(i) + 0.5) / n - 0.5), lod);
    }
    return acc / n;
}

void main() {
    vec2 uv = vec2((v_local.y + 0.5 * u_paint_map.z) / u_paint_map.z,
                   (v_local.x - u_paint_map.x) / u_paint_map.y);
    vec4 p = u_paint_map.w > 0.5 ? sample_paint(uv) : vec4(0.0, 0.0, 0.0, 0.5);
    vec3 v = v_world - u_cam_pos;
    float d = length(v);
    float g1 = 0.5, g2 = value_noise(v_world.xy * 0.08);
    if (d < 1500.0) g1 = value_noise(v_world.xy * 1.7);
    vec3 albedo = v_albedo * (0.85 + 0.3 * g1) * (0.8 + 0.4 * p.a) * (0.9 + 0.2 * g2);
    if (u_unpaved > 0.5) {
        // grass, gravel, dirt (scenes.surfaces): G worn wheel tracks, B white edge markers, no paint
        albedo = mix(albedo, u_track_albedo * (0.8 + 0.4 * g1), 0.75 * p.g);
        albedo = mix(albedo, vec3(u_paint_albedo), p.b);
    } else {
        albedo *= 1.0 - 0.55 * p.g;                           // tyre rubber
        albedo *= 1.0 - 0.35 * p.b;                           // joints / repairs / cracks
    }
    float paint = p.r * (1.0 - u_wear * smoothstep(0.3, 0.8, g2 + 0.3 * g1));
    albedo = mix(albedo, vec3(u_paint_albedo), paint);
    float edge = 0.5 * u_paint_map.z - abs(v_local.y);
#if SNOW
    // snow lies on the edges first and creeps inwards as the cover grows
    float band = u_snow_cover * 0.35 * u_paint_map.z;
    float snow = (1.0 - smoothstep(band * 0.6, band, edge + 2.0 * (g2 - 0.5))) * step(0.001, u_snow_cover);
    albedo = mix(albedo, vec3(0.78, 0.80, 0.84), snow);
#else
    float snow = 0.0;
#endif
    if (u_grass_edge_m > 0.0) {
        float grass = 1.0 - smoothstep(0.0, u_grass_edge_m, edge + 1.5 * (g1 - 0.5));
        albedo = mix(albedo, vec3(0.16, 0.26, 0.08) * (0.7 + 0.6 * g2), grass);
    }
    vec3 L;
#if WET
    float wet = u_wetness * (1.0 - snow);
    albedo *= 1.0 - 0.45 * wet;
    L = albedo * (u_sun_rgb * (max(u_sun_dir.z, 0.0) * SUN_SEEN(v_world) * u_flat_sun) + u_sky_rgb);
    if (wet > 0.0) {
        // water film: Fresnel-weighted mirror of the sky, puddles from the noise
        vec3 vd = v / d;
        float c5 = 1.0 - clamp(-vd.z, 0.0, 1.0);
        float fres = 0.02 + 0.98 * c5 * c5 * c5 * c5 * c5;
        float puddle = smoothstep(0.35, 0.65, g2 * 0.7 + g1 * 0.3);
        L += wet * (0.35 + 0.65 * puddle) * fres * sky_radiance(vec3(vd.xy, -vd.z));
    }
#else
    L = albedo * (u_sun_rgb * (max(u_sun_dir.z, 0.0) * SUN_SEEN(v_world) * u_flat_sun) + u_sky_rgb);
#endif
    o_rgb = vec4(encode(apply_fog(L, v, d)), 1.0);
    uint id = v_id;
    if (u_paint_map.w > 0.5) {
        // ids from the level-0 texel under the pixel centre: exact, no filtering
        ivec2 size = textureSize(u_paint, 0);
        ivec2 t = clamp(ivec2(uv * vec2(size)), ivec2(0), size - 1);
        if (texelFetch(u_paint, t, 0).r >= 0.5) id = u_paint_id;
    }
    o_id = id;
    o_depth = dot(v, u_cam_fwd);
}
"""
)

# Depth-only passes of the flat layers (with FLAT_VS): the depth they write, no colour.
DEPTH_ONLY_FS = """
#version 330
void main() {}
"""

# Occluders: depth 0 over the landing runway (FLAT_VS with OCCLUDE_FS), and where the nose hides
# everything (NOSE_VS: pixel-exact quads, one per run of hidden pixels in a row, at the near plane).
OCCLUDE_FS = """
#version 330
void main() { gl_FragDepth = 0.0; }
"""

NOSE_VS = """
#version 330
in vec2 in_px;                 // canvas pixel corners: x right, y down (GL row 0 is the top row)
uniform vec2 u_size;
void main() {
    gl_Position = vec4(2.0 * in_px / u_size - 1.0, -1.0, 1.0);
}
"""

SOLID_VS = """
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_albedo;
in float in_id;
out vec3 v_world;
flat out vec3 v_shade;
flat out uint v_id;
void main() {
    v_world = in_pos;
    // flat faces: light them per vertex
    float sky = 0.6 + 0.4 * in_normal.z;
    v_shade = in_albedo * (u_sun_rgb * max(dot(in_normal, u_sun_dir), 0.0) + u_sky_rgb * sky);
    v_id = uint(in_id + 0.5);
    gl_Position = u_mvp * vec4(in_pos, 1.0);
}
"""

SOLID_FS = (
    SCENE_OUTPUTS
    + """
in vec3 v_world;
flat in vec3 v_shade;
flat in uint v_id;
void main() {
    vec3 v = v_world - u_cam_pos;
    float d = length(v);
    float g = value_noise(v_world.xy * 0.7 + v_world.z * 0.9);
    o_rgb = vec4(encode(apply_fog(v_shade * (0.8 + 0.4 * g), v, d)), 1.0);
    o_id = v_id;
    o_depth = dot(v, u_cam_fwd);
}
"""
)

# The sky is a dome around the camera shaded per vertex (it is smooth, and a per-pixel sky costs
# as much as the ground on llvmpipe); rings crowd towards the horizon where the haze changes
# fast. The sun's disc is a small additive billboard (SUN_*).
SKY_VS = """
in vec3 in_dir;                // unit direction, ENU
out vec3 v_rgb;
out vec3 v_lin;
out vec3 v_dir;
void main() {
    v_lin = sky_radiance(in_dir);
    v_rgb = encode(v_lin);
    v_dir = in_dir;
    vec4 p = u_mvp * vec4(u_cam_pos + in_dir * 1000.0, 1.0);
    gl_Position = p.xyww;                      // at the far plane: only where nothing else is
}
"""

# Clouds are per pixel (the only per-pixel work of the sky), compiled in only for a sky with clouds
# (``sky_fragment_shader``: llvmpipe would run the branch for every sky pixel otherwise). Where the
# view ray meets the cloud base, the layer's density mixes the sky with the cloud's own light (the sky's from below, the
# sun's through it, a bright rim towards the sun), seen through the haze up to the base.
SKY_FS = (
    SCENE_OUTPUTS
    + """
in vec3 v_rgb;
in vec3 v_lin;
in vec3 v_dir;
void main() {
    o_rgb = vec4(v_rgb, 1.0);
#if CLOUDS
    if (u_cloud_cover > 0.0 && v_dir.z > 0.0 && u_cloud_base > u_cam_pos.z) {
        vec3 d = normalize(v_dir);
        float t = (u_cloud_base - u_cam_pos.z) / max(d.z, 1e-3);
        float dens = cloud_density(u_cam_pos.xy + t * d.xy) * smoothstep(0.0, 0.06, d.z);
        float mu = max(dot(d, u_sun_dir), 0.0);
        float m2 = mu * mu, m4 = m2 * m2, m8 = m4 * m4;
        // seen from below: thin edges let the sun through (bright, a silver rim towards the sun),
        // thick middles are the grey of their shaded bases
        vec3 lit = (u_sky_rgb * 1.6 + u_sun_rgb * 0.7) * (1.35 - 0.45 * dens) + u_sun_rgb * (0.9 * m8 * (1.0 - dens));
        float T = exp(-u_beta * t);
        o_rgb = vec4(encode(mix(v_lin, lit * T + u_fog_rgb * (1.0 - T), dens)), 1.0);
    }
#endif
    o_id = 0u;
    o_depth = uintBitsToFloat(0x7F800000u);  // +inf
}
"""
)

SUN_VS = """
in vec2 in_corner;             // -1..1
uniform vec3 u_right;          // ENU unit vectors across the billboard
uniform vec3 u_up;
uniform float u_half_angle;    // radians
out vec2 v_q;
void main() {
    v_q = in_corner;
    vec3 d = u_sun_dir + (in_corner.x * u_right + in_corner.y * u_up) * tan(u_half_angle);
    vec4 p = u_mvp * vec4(u_cam_pos + d * 1000.0, 1.0);
    gl_Position = p.xyww;
}
"""

SUN_FS = """
in vec2 v_q;
uniform float u_half_angle;
uniform vec3 u_disc_rgb;       // exposed, fogged
layout(location = 0) out vec4 o_rgb;
void main() {
    float r = length(v_q) * degrees(u_half_angle);   // degrees from the sun's centre
    float disc = 1.0 - smoothstep(0.24, 0.30, r);
    float aureole = exp(-r * 2.2) * 0.35;
    o_rgb = vec4(u_disc_rgb * (disc + aureole), 0.0);
}
"""

LIGHT_VS = """
in vec3 in_pos;
in vec3 in_rgb;
in vec4 in_dir;        // xyz emission axis (unit), w: 0 omni, 1 directional, 2 PAPI
in float in_papi_deg;  // PAPI unit setting: white above, red below
uniform float u_fy;
uniform float u_gain;
uniform float u_glow_px;
uniform bool u_id_pass;
out vec3 v_rgb;
out vec3 v_glow_rgb;
out float v_core;
out float v_glow;
void main() {
    vec3 to_cam = u_cam_pos - in_pos;
    float d = length(to_cam);
    vec3 tc = to_cam / d;
    float k = 1.0;
    if (in_dir.w > 0.5) k = smoothstep(-0.05, 0.35, dot(tc, in_dir.xyz));
    vec3 rgb = in_rgb;
    if (in_dir.w > 1.5) {
        float elev = degrees(asin(clamp(tc.z, -1.0, 1.0)));
        rgb = elev > in_papi_deg ? vec3(1.0, 0.95, 0.85) : vec3(1.0, 0.08, 0.04);
    }
    float T = exp(-u_beta * d);
    // the lamp shrinks with distance; fog scatters part of its light into a halo around it
    float core_px = max(1.5, u_fy * 0.5 / d);
    float glow_px = u_glow_px * (1.0 - T);
    vec3 lamp = rgb * k * u_gain * u_exposure;
    v_rgb = lamp * T;
    v_glow_rgb = lamp * 0.02 * (1.0 - T) * sqrt(T);
    // The sprite reaches as far as its core or its glow can lift a pixel by half an 8-bit step
    // (LIGHT_FS: exp(-10 r^2 / core^2), exp(-8 r^2 / glow^2), r in pixels), plus a pixel: in fog
    // the far lamps' glow fades to nothing long before its sprite would end.
    float c = 510.0 * max(v_rgb.r, max(v_rgb.g, v_rgb.b));
    float g = 510.0 * max(v_glow_rgb.r, max(v_glow_rgb.g, v_glow_rgb.b));
    float reach = max(c > 1.0 ? core_px * sqrt(log(c) / 10.0) : 0.0, g > 1.0 ? glow_px * sqrt(log(g) / 8.0) : 0.0);
    gl_PointSize = min(min(2.0 * core_px + 2.0 * glow_px, 64.0), 2.0 * reach + 2.0);
    v_core = core_px / gl_PointSize;
    v_glow = glow_px / gl_PointSize;
    // pull the sprite towards the camera so the ground under the lamp does not hide it
    vec3 p = in_pos + tc * min(0.003 * d + 0.5, 30.0);
    gl_Position = u_mvp * vec4(p, 1.0);
    if (u_id_pass) {
        // the id pass (scenes.lights.LIGHT_ID_FS): the lamp's own disc, only where it shines
        gl_PointSize = clamp(u_fy / d, 1.0, 16.0);
        if (max(v_rgb.r, max(v_rgb.g, v_rgb.b)) < 0.02) gl_Position = vec4(0.0, 0.0, 2.0, 1.0);
    }
}
"""

LIGHT_FS = """
in vec3 v_rgb;
in vec3 v_glow_rgb;
in float v_core;
in float v_glow;
layout(location = 0) out vec4 o_rgb;
void main() {
    vec2 q = gl_PointCoord - 0.5;
    float r2 = dot(q, q) * 4.0;
    float core = exp(-r2 / max(v_core * v_core, 1e-6) * 2.5);
    float glow = exp(-r2 / max(v_glow * v_glow, 1e-6) * 2.0);
    o_rgb = vec4(v_rgb * core + v_glow_rgb * glow, 0.0);
}
"""


@dataclass(frozen=True)
class FlatFeatures:
    """What the ground and pavement shaders compile in for a frame. llvmpipe shades both sides of
    a branch on a uniform, so weather a frame does not have is compiled out rather than skipped
    (at 1280x720 the cloud shadows alone cost a sixth of a clear frame); a feature that is off
    adds exactly nothing, so a frame's bytes do not depend on which variant drew it."""

    clouds: bool = True  # cloud shadows on the ground
    snow: bool = True  # snow cover
    wet: bool = True  # the water film of a wet runway

    def defines(self) -> str:
        return (f"#define CLOUDS {int(self.clouds)}\n#define SNOW {int(self.snow)}\n#define WET {int(self.wet)}\n"
                "#if CLOUDS\n#define SUN_SEEN(p) cloud_shadow(p)\n#else\n#define SUN_SEEN(p) 1.0\n#endif\n")


def flat_fragment_shader(kind: str, features: FlatFeatures) -> str:
    """``GROUND_FS`` (kind "ground") or ``PAVEMENT_FS`` ("pavement") with ``features`` compiled in
    (append to ``COMMON``)."""
    body = {"ground": GROUND_FS, "pavement": PAVEMENT_FS}[kind]
    return features.defines() + body


def sky_fragment_shader(clouds: bool) -> str:
    """``SKY_FS`` with the cloud layer compiled in or out (append to ``COMMON``)."""
    return f"#define CLOUDS {int(clouds)}\n" + SKY_FS
