"""GLSL for the head, the eyes, the anti-aliasing pass and a background image.

Skin is lit per vertex and only textured per fragment: on llvmpipe every fragment is paid
for on the CPU, and the head's triangles are a few pixels each, so lighting in the vertex
shader costs a fraction of lighting per pixel and looks the same at the vertex spacing the
tessellation gives. The lighting: key, fill and rim lights, diffuse wrapped past the
terminator (red furthest: a cheap stand-in for light scattered under the skin), a Blinn
highlight raised at grazing angles by Schlick's Fresnel term, and a baked ambient occlusion
per vertex (`in_occlusion`, 0 open .. 1 enclosed; a renderer that does not bake it leaves
the attribute unset, which reads as 0). The eyes are shaded per fragment: the cornea's
highlight is a few pixels across and needs the normal at every pixel; so are the teeth,
whose decimated mesh speckled when lit per vertex.
"""

from __future__ import annotations

SURFACE_VERTEX = """
#version 330
const float INSIDE_SHADE = 0.6;  // how much of the open sky a two-sided part's inside loses
uniform mat4 u_model;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_specular;
uniform float u_shininess;
uniform vec3 u_key_dir;  // unit vectors in camera space, normalized once on the CPU
uniform vec3 u_key_color;
uniform vec3 u_fill_dir;
uniform vec3 u_fill_color;
uniform vec3 u_rim_dir;
uniform vec3 u_rim_color;
uniform float u_ambient;
uniform float u_inside;  // 1 drawing a two-sided part's back faces (PartTopology.two_sided)
uniform float u_cards;  // 1 for cards carrying strands (PartTopology.cards): no rim, no Fresnel rise
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in float in_occlusion;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out vec3 v_diffuse;  // linear light that multiplies the albedo
out vec3 v_specular;  // linear light added over it
out float v_open;  // 1 - the baked occlusion, as the light takes it (the teeth light per fragment)
void main() {
    vec4 view_pos = u_view * (u_model * vec4(in_position, 1.0));
    // a back face is lit from the inside, shaded by the surface round it (the bake sees the outside)
    vec3 n = normalize(mat3(u_view) * (mat3(u_model) * in_normal)) * (1.0 - 2.0 * u_inside);
    vec3 v = normalize(-view_pos.xyz);
    // a mouth baked shut still shows its teeth open
    float open = (1.0 - clamp(in_occlusion, 0.0, 0.75)) * (1.0 - INSIDE_SHADE * u_inside);
    const vec3 wrap = vec3(0.3, 0.14, 0.1);  // diffuse wraps past the terminator, red furthest
    vec3 key = clamp((vec3(dot(n, u_key_dir)) + wrap) / (1.0 + wrap), 0.0, 1.0);
    float fill = max(dot(n, u_fill_dir), 0.0);
    float sky = 0.75 + 0.25 * n.y;  // ambient a little brighter from above
    vec3 diffuse = u_ambient * sky * open + (fill * u_fill_color) * open
        + (key * u_key_color) * (0.3 + 0.7 * open);
    float ndv = max(dot(n, v), 0.0);
    vec3 h = normalize(u_key_dir + v);
    float fresnel = pow(1.0 - max(dot(v, h), 0.0), 5.0) * (1.0 - u_cards);
    float lit = dot(n, u_key_dir) > 0.0 ? 1.0 : 0.0;
    float highlight = lit * u_specular * (1.0 + 4.0 * fresnel) * pow(max(dot(n, h), 0.0), u_shininess);
    float edge = 1.0 - ndv;
    float behind = 0.5 + 0.5 * max(dot(n, u_rim_dir), 0.0);
    vec3 rim = u_rim_color * (edge * edge * edge * behind) * open * (1.0 - u_cards);
    v_diffuse = diffuse + 0.5 * rim;
    v_specular = highlight * open * u_key_color + 0.5 * rim;
    v_open = open;
    v_pos = view_pos.xyz;
    v_normal = n;
    v_uv = in_uv;
    gl_Position = u_proj * view_pos;
}
"""

LIT_FRAGMENT_INPUTS = """
uniform vec3 u_color;
uniform bool u_textured;
uniform sampler2D u_texture;
in vec2 v_uv;
in vec3 v_diffuse;
in vec3 v_specular;
out vec4 f_color;
"""
"""What a fragment shader lit by the vertex shader's light takes (the plain, trimmed and strands ones)."""

SURFACE_FRAGMENT = (
    "#version 330\n"
    + LIT_FRAGMENT_INPUTS
    + """
// Per-fragment work is what a software rasterizer (llvmpipe) pays for: one texture read
// and the vertex shader's light (gamma 2, square and sqrt, instead of 2.2).
void main() {
    vec3 base = u_textured ? texture(u_texture, v_uv).rgb : u_color;
#ifdef TRIMMED
    // the texture's alpha is a trimming mask (the openings of a fitted surface), read at
    // full resolution: a mip level averages a thin opening (the eyes) away
    if (textureLod(u_texture, v_uv, 0.0).a < 0.5) discard;
#endif
    f_color = vec4(sqrt(clamp(base * base * v_diffuse + v_specular, 0.0, 1.0)), 1.0);
}
"""
)

TRIMMED_FRAGMENT = SURFACE_FRAGMENT.replace("#version 330\n", "#version 330\n#define TRIMMED\n", 1)
"""The same shading for parts whose RGBA texture trims them (kept apart: see GLScene)."""

STRANDS_FRAGMENT = (
    "#version 330\n"
    + LIT_FRAGMENT_INPUTS
    + """
// Strands thinner than a pixel (PartTopology.strands: the lashes, the hair where it thins at
// its hairline), blended over what is drawn: the mip level's alpha is how much of the pixel
// they cover (raised by half: the strands' colour is dark and a lash line reads bolder than
// its hairs). Alpha-tested, as trimmed surfaces are, they broke into scattered dots.
void main() {
    vec4 texel = texture(u_texture, v_uv);
    float cover = min(1.0, 1.5 * texel.a);
    if (cover < 0.02) discard;
    vec3 base = u_textured ? texel.rgb : u_color;
    f_color = vec4(sqrt(clamp(base * base * v_diffuse + v_specular, 0.0, 1.0)), cover);
}
"""
)
"""The shading of strands short of full coverage, the lashes and the hairline (GLScene draws
them last, blended, writing no depth)."""

TOOTH_FRAGMENT = """
#version 330
uniform vec3 u_color;
uniform bool u_textured;
uniform sampler2D u_texture;
uniform float u_specular;
uniform float u_shininess;
uniform vec3 u_key_dir;
uniform vec3 u_key_color;
uniform vec3 u_fill_dir;
uniform vec3 u_fill_color;
uniform float u_ambient;
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in float v_open;
out vec4 f_color;

// The teeth, lit per fragment from the interpolated normal: their mesh is decimated, and
// lit per vertex its few, sharply turned normals showed as grey speckle. Enamel scatters
// light, so the terminator is soft (wrapped half-way round); a small wet highlight. Their
// own occlusion (v_open: 1 at the incisors' faces, 0.25 at the molars, their depth behind
// the lips) shades every light, the key down to an eighth: lit as the skin is (a floor of
// 0.3 of the key), the side teeth stood out as bright grey wedges in the mouth's corners,
// where the cheeks leave them in shadow. There the light is the mouth's, bounced off its
// red inside, and it does not follow the cusps: the normal turns towards the eye as the
// tooth goes deeper (the molars' cusps, lit by their own normals, read as crumpled paper).
void main() {
    float front = smoothstep(0.25, 1.0, v_open);  // 1 at the incisors' faces, 0 at the molars
    float shade = 0.12 + 0.88 * front;
    vec3 v = normalize(-v_pos);
    vec3 n = normalize(mix(v, normalize(v_normal), 0.2 + 0.8 * front));
    float key = clamp((dot(n, u_key_dir) + 0.5) / 1.5, 0.0, 1.0);
    float fill = clamp((dot(n, u_fill_dir) + 0.5) / 1.5, 0.0, 1.0);
    float sky = 0.75 + 0.25 * n.y;
    vec3 bounce = mix(vec3(1.0, 0.85, 0.78), vec3(1.0), front);
    vec3 diffuse = (u_ambient * sky + fill * u_fill_color + key * u_key_color) * shade * bounce;
    vec3 h = normalize(u_key_dir + v);
    float highlight = u_specular * pow(max(dot(n, h), 0.0), u_shininess) * shade;
    vec3 base = u_textured ? texture(u_texture, v_uv).rgb : u_color;
    f_color = vec4(sqrt(clamp(base * base * diffuse + highlight * u_key_color, 0.0, 1.0)), 1.0);
}
"""
"""The teeth's shading (GLScene gives it to the part named "teeth")."""

EYE_FRAGMENT = """
#version 330
uniform vec3 u_color;
uniform bool u_textured;
uniform sampler2D u_texture;
uniform vec3 u_key_dir;
uniform vec3 u_key_color;
uniform vec3 u_fill_dir;
uniform vec3 u_fill_color;
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_diffuse;
in vec3 v_specular;
out vec4 f_color;

// The eyeball: the vertex light for the sclera and iris, and a wet cornea's sharp
// reflections of the key and fill lights, per fragment (the eyes are small on screen).
void main() {
    vec3 base = u_textured ? texture(u_texture, v_uv).rgb : u_color;
    vec3 n = normalize(v_normal);
    vec3 v = normalize(-v_pos);
    // the cornea bulges with about half the eyeball's radius, so its normal turns twice as
    // fast: the eyeball's normal meets a light's reflection at half the angle (l + 3v)
    float key = pow(max(dot(n, normalize(u_key_dir + 3.0 * v)), 0.0), 1500.0);
    float fill = pow(max(dot(n, normalize(u_fill_dir + 3.0 * v)), 0.0), 1500.0);
    vec3 glint = 1.5 * key * u_key_color + 0.6 * fill * u_fill_color;
    f_color = vec4(sqrt(clamp(base * base * v_diffuse + v_specular + glint, 0.0, 1.0)), 1.0);
}
"""

DEPTH_FRAGMENT = """
#version 330
uniform bool u_trimmed;
uniform sampler2D u_texture;
in vec2 v_uv;
out vec4 f_color;

// Depth only (baking occlusion): trimmed openings are holes, as they are when drawn.
void main() {
    if (u_trimmed && textureLod(u_texture, v_uv, 0.0).a < 0.5) discard;
    f_color = vec4(1.0);
}
"""

SCREEN_VERTEX = """
#version 330
in vec2 in_pos;
out vec2 v_uv;
void main() {
    v_uv = in_pos * 0.5 + 0.5;
    gl_Position = vec4(in_pos, 0.0, 1.0);
}
"""

FXAA_FRAGMENT = """
#version 330
uniform sampler2D u_image;
uniform vec2 u_texel;  // 1 / size
in vec2 v_uv;
out vec4 f_color;

// FXAA, the cheap form (Lottes' FXAA 3.11 "console" variant): luma of the four diagonal
// neighbours finds the edge's direction; two or four reads along it blend the stair steps.
// A pixel with little contrast around it keeps its colour.
float luma(vec3 c) { return dot(c, vec3(0.299, 0.587, 0.114)); }
void main() {
    vec3 centre = texture(u_image, v_uv).rgb;
    float nw = luma(texture(u_image, v_uv + vec2(-0.5, -0.5) * u_texel).rgb);
    float ne = luma(texture(u_image, v_uv + vec2(0.5, -0.5) * u_texel).rgb);
    float sw = luma(texture(u_image, v_uv + vec2(-0.5, 0.5) * u_texel).rgb);
    float se = luma(texture(u_image, v_uv + vec2(0.5, 0.5) * u_texel).rgb);
    float m = luma(centre);
    float lo = min(m, min(min(nw, ne), min(sw, se)));
    float hi = max(m, max(max(nw, ne), max(sw, se)));
    if (hi - lo < max(0.05, hi * 0.125)) {
        f_color = vec4(centre, 1.0);
        return;
    }
    vec2 dir = vec2(-((nw + ne) - (sw + se)), (nw + sw) - (ne + se));
    float reduce = max((nw + ne + sw + se) * 0.03125, 1.0 / 128.0);
    float scale = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * scale, vec2(-8.0), vec2(8.0)) * u_texel;
    vec3 a = 0.5 * (texture(u_image, v_uv - dir * (1.0 / 6.0)).rgb
        + texture(u_image, v_uv + dir * (1.0 / 6.0)).rgb);
    vec3 b = 0.5 * a + 0.25 * (texture(u_image, v_uv - dir * 0.5).rgb
        + texture(u_image, v_uv + dir * 0.5).rgb);
    float lb = luma(b);
    f_color = vec4((lb < lo || lb > hi) ? a : b, 1.0);
}
"""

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
