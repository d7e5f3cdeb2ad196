"""The paper's plain method, kept as the benchmark's speed baseline (Takada, Dobashi and Yamamoto,
*A Fast Method for Rendering Three-Dimensional Objects Illuminated by Skylight on Graphics
Hardware*): for every sky element one depth pass (its shadow map) and one blended pass adding its
contribution. Its own small GL code, independent of the renderer's atlas/bit-visibility pipeline.
"""
from __future__ import annotations

import time

import moderngl
import numpy as np

from render.gpu.camera import gl_matrix_bytes
from render.gpu.light_frames import fit_light_frames, occluder_face_mask
from render.gpu.renderer import RenderSettings

_BASELINE_SHADER = """
#version 430 core
#if defined VERTEX_SHADER
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform sampler2D shadow_map;
uniform mat4 light_matrix;
uniform vec3 vector;        // V_k [lx]
uniform vec3 direction;     // d_k
uniform float texel;        // shadow-map texel [m]
uniform float depth_extent; // far - near [m]
uniform int use_map;
uniform float normal_offset_texels;   // the renderer's bias settings (RenderSettings)
uniform float depth_bias_texels;
out vec4 out0;
void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(receiver_position, pix, 0);
    if (p.w < 0.5) discard;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    float f = max(0.0, dot(n, vector));
    if (f <= 0.0) discard;
    float lit = 1.0;
    if (use_map == 1) {
        float c = clamp(abs(dot(n, direction)), 0.05, 1.0);
        vec3 q = p.xyz + n * (normal_offset_texels * texel);
        vec4 clip = light_matrix * vec4(q, 1.0);
        vec2 uv = clip.xy * 0.5 + 0.5;
        if (all(greaterThanEqual(uv, vec2(0.0))) && all(lessThan(uv, vec2(1.0)))) {
            float stored = texture(shadow_map, uv).r;
            float depth = clip.z * 0.5 + 0.5;
            float slope = sqrt(1.0 - c * c) / c;
            float bias = texel * depth_bias_texels * (1.0 + min(slope, 3.0)) / depth_extent;
            if (stored < 1.0 && depth > stored + bias) lit = 0.0;
        }
    }
    out0 = vec4(lit * f, 0.0, 0.0, 0.0);
}
#endif
"""


_DEPTH_SHADER = """
#version 430 core
#if defined VERTEX_SHADER
uniform mat4 light_matrix;
in vec3 in_position;
void main() { gl_Position = light_matrix * vec4(in_position, 1.0); }
#elif defined FRAGMENT_SHADER
void main() {}
#endif
"""


def _program(ctx, source: str):
    head, body = source.strip().split("\n", 1)
    return ctx.program(vertex_shader=f"{head}\n#define VERTEX_SHADER\n{body}",
                       fragment_shader=f"{head}\n#define FRAGMENT_SHADER\n{body}")


class StraightforwardLoop:
    """The paper's plain method: per element, one depth pass and one blended pass (float32 target).

    Its own small GL code, independent of the renderer's atlas/bit-visibility pipeline; it takes
    the receivers (world position, normal) of a camera view from a renderer's result.
    """

    def __init__(self, ctx: moderngl.Context, scene):
        self.ctx = ctx
        self.scene = scene
        self.depth_prog = _program(ctx, _DEPTH_SHADER)
        self.pass_prog = _program(ctx, _BASELINE_SHADER)

    def render(self, positions: np.ndarray, normals: np.ndarray, mask: np.ndarray, sky, resolution: int):
        """Illuminance (H,W) [lx] (row 0 at the top, like ``render_image``) and stats."""
        ctx = self.ctx
        t0 = time.perf_counter()
        h, w = mask.shape
        pos = np.zeros((h, w, 4), "f4")
        nrm = np.zeros((h, w, 4), "f4")
        pos[..., :3], pos[..., 3] = positions, mask
        nrm[..., :3] = normals
        pos, nrm = pos[::-1].copy(), nrm[::-1].copy()
        tex_p = ctx.texture((w, h), 4, data=pos.tobytes(), dtype="f4")
        tex_n = ctx.texture((w, h), 4, data=nrm.tobytes(), dtype="f4")
        for t in (tex_p, tex_n):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        target = ctx.texture((w, h), 4, dtype="f4")
        fbo = ctx.framebuffer(color_attachments=[target])
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        depth = ctx.depth_texture((resolution, resolution))
        depth.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth.compare_func = ""
        shadow_fbo = ctx.framebuffer(depth_attachment=depth)
        hit = positions[mask].astype(np.float64)
        lo, hi = hit.min(0), hit.max(0)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        scene = self.scene
        occ = occluder_face_mask(scene.vertices, scene.faces, scene.face_normals, corners)
        # The same depth pass as the renderer's: faces of solids looking at the light, others both sides.
        closed = scene.face_closed if scene.face_closed is not None else np.zeros(len(scene.faces), bool)
        solid_faces, open_faces = np.nonzero(occ & closed)[0], np.nonzero(occ & ~closed)[0]
        tri = scene.vertices[scene.faces[np.concatenate([solid_faces, open_faces])]].reshape(-1, 3)
        solid_vertices = 3 * len(solid_faces)
        buf = ctx.buffer(tri.astype("f4").tobytes() if len(tri) else np.zeros(9, "f4").tobytes())
        vao = ctx.vertex_array(self.depth_prog, [(buf, "3f", "in_position")])
        quad = ctx.vertex_array(self.pass_prog, [])
        frames = fit_light_frames(sky.directions, tri if len(tri) else np.zeros((0, 3)), corners, resolution)
        matrices = frames.matrices()
        texels = frames.texel_size(resolution)
        extents = np.ptp(frames.depth_range, axis=1)
        prog = self.pass_prog
        prog["receiver_position"].value = 1
        prog["receiver_normal"].value = 2
        prog["shadow_map"].value = 0
        defaults = RenderSettings()
        prog["normal_offset_texels"].value = defaults.normal_offset_texels
        prog["depth_bias_texels"].value = defaults.depth_bias_texels
        tex_p.use(location=1)
        tex_n.use(location=2)
        passes = 0
        for k in range(len(sky.directions)):
            # depth pass: this element's shadow map
            shadow_fbo.use()
            shadow_fbo.clear(depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.BLEND)
            self.depth_prog["light_matrix"].write(gl_matrix_bytes(matrices[k]))
            if solid_vertices:
                ctx.enable(moderngl.CULL_FACE)
                vao.render(moderngl.TRIANGLES, vertices=solid_vertices)
                ctx.disable(moderngl.CULL_FACE)
            if len(tri) > solid_vertices:
                vao.render(moderngl.TRIANGLES, vertices=len(tri) - solid_vertices, first=solid_vertices)
            ctx.disable(moderngl.DEPTH_TEST)
            # blended pass: add its contribution
            fbo.use()
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            depth.use(location=0)
            prog["light_matrix"].write(gl_matrix_bytes(matrices[k]))
            prog["vector"].value = tuple(float(x) for x in sky.irradiance_vectors[k])
            prog["direction"].value = tuple(float(x) for x in sky.directions[k])
            prog["texel"].value = float(texels[k])
            prog["depth_extent"].value = float(extents[k])
            prog["use_map"].value = int(frames.needs_map[k])
            quad.render(moderngl.TRIANGLES, vertices=3)
            ctx.disable(moderngl.BLEND)
            passes += 2
        out = np.frombuffer(target.read(), "f4").reshape(h, w, 4)[::-1, :, 0].copy()
        # Bind framebuffer 0 before releasing the bound one: moderngl would rebind the deleted
        # framebuffer when the next is created (GL_INVALID_OPERATION; see Gpu.park).
        ctx.detect_framebuffer(0).use()
        for obj in (quad, vao, buf, shadow_fbo, depth, fbo, target, tex_p, tex_n):
            obj.release()
        return out, {"passes": passes, "shadow_maps": len(sky.directions), "seconds": time.perf_counter() - t0}

    def release(self):
        self.depth_prog.release()
        self.pass_prog.release()
