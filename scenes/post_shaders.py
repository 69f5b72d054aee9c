"""GLSL for what is drawn over the finished scene: rain streaks, snowflakes, lens drops, sun
glare, and the MSAA resolve of ids and depth.

Each overlay touches only the pixels it covers (lines, points, small quads, and for the glare
the rectangle of pixels it can change). Positions come from seeded generators on the CPU
(``scenes.weather``), so the same seeds give the same bytes.
"""

FULLSCREEN_VS = """
#version 330
void main() {
    vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
    gl_Position = vec4(p, 0.0, 1.0);
}
"""

# MSAA: ids and depth are not averaged. Each pixel takes the id most of its samples hold (ties:
# the lower sample index), and the depth of that sample. For a straight edge the centre is inside
# exactly when more than half the pixel's area is, so the vote approximates the exact
# centre-sampled id without a second draw.
RESOLVE_FS = """
#version 330
uniform usampler2DMS u_ids;
uniform sampler2DMS u_depth;
uniform int u_samples;
layout(location = 0) out uint o_id;
layout(location = 1) out float o_depth;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    uint ids[4];
    for (int i = 0; i < u_samples; i++) ids[i] = texelFetch(u_ids, p, i).r;
    int best = 0, best_n = 0;
    for (int i = 0; i < u_samples; i++) {
        int n = 0;
        for (int j = 0; j < u_samples; j++) n += int(ids[j] == ids[i]);
        if (n > best_n) { best = i; best_n = n; }
    }
    o_id = ids[best];
    o_depth = texelFetch(u_depth, p, best).r;
}
"""

# Streaks (lines) and flakes (points) share one program: xy in pixels, alpha per vertex.
SPRITE_VS = """
#version 330
in vec2 in_px;
in float in_size;
in float in_alpha;
uniform vec2 u_size;
out float v_alpha;
void main() {
    v_alpha = in_alpha;
    gl_PointSize = in_size;
    gl_Position = vec4(2.0 * (in_px + 0.5) / u_size - 1.0, 0.0, 1.0);
}
"""

SPRITE_FS = """
#version 330
in float v_alpha;
uniform vec3 u_rgb;
uniform int u_points;
layout(location = 0) out vec4 o_rgb;
void main() {
    float a = v_alpha;
    if (u_points == 1) {
        vec2 q = gl_PointCoord - 0.5;
        a *= smoothstep(0.25, 0.12, dot(q, q));
    }
    o_rgb = vec4(u_rgb, a);
}
"""

VEIL_FS = """
#version 330
uniform vec4 u_rgba;
layout(location = 0) out vec4 o_rgb;
void main() { o_rgb = u_rgba; }
"""

# The sun's glare: a narrow core and a six-ray star, a wide halo, and a veil over the frame.
# Drawn in two parts, each only over the rectangle of pixels it can change
# (``scenes.sky_gl.glare_rects``, corners in pixels, row 0 at the top as GL's row 0 is the
# image's top row): the halo and veil are smooth, so a grid of ``GLARE_GRID`` cells over their
# rectangle carries them per vertex (within a tenth of an 8-bit step of the per-pixel law); the
# core and star are per pixel. At 1280x720 on llvmpipe the per-pixel law over the whole frame
# cost as much as a sixth of a frame.
GLARE_GRID = (40, 24)

GLARE_HALO_VS = """
#version 330
in vec2 in_uv;                 // 0..1 over the rectangle
uniform vec4 u_rect_px;        // x0, y0, x1, y1
uniform vec2 u_size;
uniform vec3 u_glare_rgb;
uniform vec2 u_sun_px;
uniform float u_width;
uniform float u_veil;          // low-sun washout: a veil over the whole frame (0 off)
out vec3 v_rgb;
void main() {
    vec2 p = mix(u_rect_px.xy, u_rect_px.zw, in_uv);
    // the value a pixel centre p + 0.5 takes in GLARE_CORE_FS's frame (gl_FragCoord - 0.5)
    vec2 d = (p - 0.5 - u_sun_px) / u_width;
    v_rgb = u_glare_rgb * (0.10 / (1.0 + dot(d, d) / 0.04) + 0.03 + u_veil);
    gl_Position = vec4(2.0 * p / u_size - 1.0, 0.0, 1.0);
}
"""

GLARE_HALO_FS = """
#version 330
in vec3 v_rgb;
layout(location = 0) out vec4 o_rgb;
void main() { o_rgb = vec4(v_rgb, 0.0); }
"""

RECT_VS = """
#version 330
uniform vec4 u_rect_px;        // x0, y0, x1, y1
uniform vec2 u_size;
void main() {
    vec2 p = vec2((gl_VertexID & 1) == 1 ? u_rect_px.z : u_rect_px.x, gl_VertexID >= 2 ? u_rect_px.w : u_rect_px.y);
    gl_Position = vec4(2.0 * p / u_size - 1.0, 0.0, 1.0);
}
"""

GLARE_CORE_FS = """
#version 330
uniform vec3 u_glare_rgb;
uniform vec2 u_sun_px;
uniform float u_width;
layout(location = 0) out vec4 o_rgb;
void main() {
    vec2 d = (gl_FragCoord.xy - 0.5 - u_sun_px) / u_width;
    float r = max(length(d), 1e-4);
    float c = d.x / r;
    float c3 = abs(4.0 * c * c * c - 3.0 * c);           // |cos 3a|: a six-ray star
    float s = c3 * c3; s *= s; s *= s; s *= s; s *= s; s *= s;   // ^64
    float core = 0.5 / (1.0 + r * r / 0.000225);
    o_rgb = vec4(u_glare_rgb * (core + 0.25 * s * exp(-r * 9.0)), 0.0);
}
"""

# A water drop on the lens acts as a tiny ball lens: it shows a flipped, magnified, blurred
# patch of the scene around it, with a darker rim.
DROP_VS = """
#version 330
in vec2 in_corner;     // -1..1
in vec3 in_drop;       // centre x, y (px), radius (px)
uniform vec2 u_size;
out vec2 v_q;
flat out vec3 v_drop;
void main() {
    v_q = in_corner;
    v_drop = in_drop;
    vec2 px = in_drop.xy + in_corner * in_drop.z;
    gl_Position = vec4(2.0 * (px + 0.5) / u_size - 1.0, 0.0, 1.0);
}
"""

DROP_FS = """
#version 330
in vec2 v_q;
flat in vec3 v_drop;
uniform sampler2D u_scene;
uniform vec2 u_size;
layout(location = 0) out vec4 o_rgb;
void main() {
    float q2 = dot(v_q, v_q);
    if (q2 > 1.0) discard;
    vec2 src = v_drop.xy - v_q * v_drop.z * 2.2;
    vec2 uv = (src + 0.5) / u_size;
    vec2 o = vec2(1.5) / u_size;
    vec3 c = 0.25 * (texture(u_scene, uv + o).rgb + texture(u_scene, uv - o).rgb
                   + texture(u_scene, uv + vec2(o.x, -o.y)).rgb + texture(u_scene, uv + vec2(-o.x, o.y)).rgb);
    float rim = smoothstep(0.55, 1.0, q2);
    o_rgb = vec4(c * (1.0 - 0.45 * rim) + 0.04, 1.0);
}
"""
