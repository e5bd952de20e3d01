"""The GL renderer's GLSL, turned into GLSL ES 3.00 for WebGL2 when the page is served.

The shading is plugins/gl's own source (plugins.gl.shader_sources), so a change to the
lighting there shows on the page too; converting it is the version line (`#version 300 es`)
and high default precisions. The page tessellates NURBS parts on the GPU in a pass of its
own before drawing: one vertex per grid point evaluates the surface from the posed control
net, the basis values and the seam welds (textures and attributes, export.py) and transform
feedback writes position and normal into the buffer that plugins/gl's vertex shader then
reads as its `in_position` and `in_normal`, as it reads the CPU's in the GL renderers.
Evaluating in the drawing vertex shader instead ran the evaluation once per index, six
times per vertex, which made software WebGL (SwiftShader) several times slower.
"""

from __future__ import annotations

from mimika.pipeline.api import Shading, StageError

ES_HEADER = "#version 300 es\nprecision highp float;\nprecision highp int;\nprecision highp sampler2D;\n"

NURBS_EVALUATION = """
uniform sampler2D u_net;      // (m wide, n high) homogeneous control points: w * P, w
uniform sampler2D u_basis_u;  // (K_u wide, nu high): column, N(u), N'(u)
uniform sampler2D u_basis_v;
uniform int u_ku;
uniform int u_kv;
uniform mat4 u_part;          // a rigid turn of the part (eyes, jaw); identity otherwise
in vec4 a_grid;               // i, j of this vertex; i, j of the vertex its normal comes from
in vec2 a_weld;               // a seam vertex: its row of u_weld and its weight (x < 0: none)
uniform sampler2D u_weld;     // per row 16 texels: flat control index of the other surface, N, N_u, N_v
uniform sampler2D u_weld_net; // the other surface's posed net
uniform int u_weld_m;
uniform float u_weld_sign;
vec3 in_position;
vec3 in_normal;

void mimika_surface(int i, int j, out vec3 point, out vec3 normal) {
    vec4 s = vec4(0.0), su = vec4(0.0), sv = vec4(0.0);
    for (int l = 0; l < u_kv; ++l) {
        vec3 bv = texelFetch(u_basis_v, ivec2(l, j), 0).xyz;
        vec4 t = vec4(0.0), tu = vec4(0.0);
        for (int k = 0; k < u_ku; ++k) {
            vec3 bu = texelFetch(u_basis_u, ivec2(k, i), 0).xyz;
            vec4 p = texelFetch(u_net, ivec2(int(bv.x), int(bu.x)), 0);
            t += bu.y * p;
            tu += bu.z * p;
        }
        s += bv.y * t;
        su += bv.y * tu;
        sv += bv.z * t;
    }
    point = s.xyz / s.w;
    // the normal's direction is (S_u,h - P w_u) x (S_v,h - P w_v): the 1/w factor drops out
    normal = normalize(cross(su.xyz - point * su.w, sv.xyz - point * sv.w));
}

void mimika_pose() {
    vec3 normal;
    mimika_surface(int(a_grid.x), int(a_grid.y), in_position, normal);
    if (a_grid.z != a_grid.x || a_grid.w != a_grid.y) {  // a pole: a neighbour's normal
        vec3 unused;
        mimika_surface(int(a_grid.z), int(a_grid.w), unused, normal);
    }
    if (a_weld.x >= 0.0) {  // blend toward the other surface's posed point and normal
        int row = int(a_weld.x);
        vec3 p = vec3(0.0), su = vec3(0.0), sv = vec3(0.0);
        for (int k = 0; k < 16; ++k) {
            vec4 b = texelFetch(u_weld, ivec2(k, row), 0);
            int index = int(b.x);
            vec4 c = texelFetch(u_weld_net, ivec2(index % u_weld_m, index / u_weld_m), 0);
            vec3 q = c.xyz / c.w;
            p += b.y * q;
            su += b.z * q;
            sv += b.w * q;
        }
        vec3 seam = normalize(u_weld_sign * cross(su, sv));
        in_position += a_weld.y * (p - in_position);
        normal = normalize(normal + a_weld.y * (seam - normal));
    }
    in_position = (u_part * vec4(in_position, 1.0)).xyz;
    in_normal = normalize(mat3(u_part) * normal);
}
"""


def to_es(source: str) -> str:
    """GLSL 3.30 -> GLSL ES 3.00: the version line and default precisions."""
    lines = source.lstrip().split("\n", 1)
    if not lines[0].startswith("#version"):
        raise StageError("the shading's shader has no #version line to convert")
    return ES_HEADER + (lines[1] if len(lines) > 1 else "")


def tessellate_vertex() -> str:
    """The tessellation pass: one NURBS evaluation per vertex, written out by transform
    feedback as the position and normal the GL vertex shader then takes as attributes."""
    body = (
        NURBS_EVALUATION
        + """
out vec3 tf_position;
out vec3 tf_normal;
void main() {
    mimika_pose();
    tf_position = in_position;
    tf_normal = in_normal;
    gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
    gl_PointSize = 1.0;
}
"""
    )
    return ES_HEADER + body


TESSELLATE_FRAGMENT = ES_HEADER + "out vec4 f_color;\nvoid main() { f_color = vec4(0.0); }\n"
"""Never run: the tessellation pass discards its rasterization."""


def page_shaders(shading: Shading) -> dict[str, str]:
    """What the page compiles: the tessellation pass, the shading's (plugins/gl's) vertex
    shader and its fragment shaders (plain, trimmed, the eyeballs', the teeth's, the lashes')."""
    gl = shading.sources()
    return {
        "tessellate_vertex": tessellate_vertex(),
        "tessellate_fragment": TESSELLATE_FRAGMENT,
        "surface_vertex": to_es(gl["surface_vertex"]),
        "fragment": to_es(gl["surface_fragment"]),
        "trimmed_fragment": to_es(gl["trimmed_fragment"]),
        "eye_fragment": to_es(gl["eye_fragment"]),
        "tooth_fragment": to_es(gl["tooth_fragment"]),
        "strands_fragment": to_es(gl["strands_fragment"]),
    }
