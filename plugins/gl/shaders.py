"""GLSL for the head (Blinn-Phong, key + fill + rim) and for a background image."""

from __future__ import annotations

SURFACE_VERTEX = """
#version 330
uniform mat4 u_model;
uniform mat4 u_view;
uniform mat4 u_proj;
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
void main() {
    vec4 view_pos = u_view * (u_model * vec4(in_position, 1.0));
    v_pos = view_pos.xyz;
    v_normal = mat3(u_view) * (mat3(u_model) * in_normal);
    v_uv = in_uv;
    gl_Position = u_proj * view_pos;
}
"""

SURFACE_FRAGMENT = """
#version 330
uniform vec3 u_color;
uniform bool u_textured;
uniform sampler2D u_texture;
uniform float u_specular;
uniform float u_shininess;
uniform vec3 u_key_dir;  // unit vectors, normalized once on the CPU
uniform vec3 u_key_color;
uniform vec3 u_fill_dir;
uniform vec3 u_fill_color;
uniform vec3 u_rim_dir;
uniform vec3 u_rim_color;
uniform float u_ambient;
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
out vec4 f_color;

// Per-fragment work is what a software rasterizer (llvmpipe) pays for: one pow (the key's
// highlight), gamma 2 (square and sqrt) instead of 2.2, a diffuse-only fill.
void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;  // inner sides (mouth cavity) lit as seen
    vec3 v = normalize(-v_pos);
    vec4 texel = u_textured ? texture(u_texture, v_uv) : vec4(u_color, 1.0);
#ifdef TRIMMED
    // the texture's alpha is a trimming mask (the openings of a fitted surface), read at
    // full resolution: a mip level averages a thin opening (the eyes) away
    if (textureLod(u_texture, v_uv, 0.0).a < 0.5) discard;
#endif
    vec3 base = texel.rgb;
    base = base * base;
    float key = max(dot(n, u_key_dir), 0.0);
    float facing = max(dot(n, normalize(u_key_dir + v)), 0.0);
    float highlight = key > 0.0 ? pow(facing, u_shininess) * u_specular : 0.0;
    vec3 light = base * (u_ambient + key * u_key_color + max(dot(n, u_fill_dir), 0.0) * u_fill_color);
    light += highlight * u_key_color;
    float edge = 1.0 - max(dot(n, v), 0.0);
    float behind = 0.5 + 0.5 * max(dot(n, u_rim_dir), 0.0);
    light += u_rim_color * (edge * edge * edge * behind) * (0.5 * base + 0.5);
    f_color = vec4(sqrt(clamp(light, 0.0, 1.0)), 1.0);
}
"""

TRIMMED_FRAGMENT = SURFACE_FRAGMENT.replace("#version 330\n", "#version 330\n#define TRIMMED\n", 1)
"""The same shading for parts whose RGBA texture trims them (kept apart: see GLScene)."""

BACKGROUND_VERTEX = """
#version 330
uniform float u_flip;
in vec2 in_pos;
out vec2 v_uv;
void main() {
    v_uv = vec2(in_pos.x * 0.5 + 0.5, in_pos.y * u_flip * 0.5 + 0.5);
    gl_Position = vec4(in_pos, 0.0, 1.0);
}
"""

BACKGROUND_FRAGMENT = """
#version 330
uniform sampler2D u_image;
in vec2 v_uv;
out vec4 f_color;
void main() {
    f_color = vec4(texture(u_image, v_uv).rgb, 1.0);
}
"""
