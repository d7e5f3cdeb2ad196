// One sky element drawn over every receiver into an 8-bit target with additive blending
// (modes `naive8`, `accum`, `bits`; DESIGN.md §3). The contribution f_k = H_k max(0, n.V_k) is
// quantised as q_k = floor(f_k * inv_scale + 0.5); OUTPUT_MODE selects what is written:
//   0: f_k itself (float target; used to check the planner's arithmetic on the CPU)
//   1: f_k * inv_scale / 255 into UNORM8 (naive8: the hardware rounds every contribution)
//   2: q_k / 255 into UNORM8 (accum: 8 bits per element, then accumulated)
//   3: the slices of q_k, SLICE_BITS bits each, into the RGBA channels of SLICE_TARGETS targets
#if defined VERTEX_SHADER
void main() {
    // A full-screen triangle.
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER
layout(std430, binding = 0) readonly buffer Elements { vec4 elements[]; };
layout(std430, binding = 1) readonly buffer Visibility { uint visibility[]; };

uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform ivec2 receiver_size;
uniform int element_index;
uniform float inv_scale;      // 1 / s [1/lx]

layout(location = 0) out vec4 out0;
#if SLICE_TARGETS > 1
layout(location = 1) out vec4 out1;
#endif

float contribution(ivec2 pix) {
    if (texelFetch(receiver_position, pix, 0).w < 0.5) return 0.0;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    vec4 e = elements[element_index];
    int slot = int(e.w);
    if (slot >= 0 && ((visibility[(slot >> 5) * count + index] >> uint(slot & 31)) & 1u) == 0u) return 0.0;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    // `precise`: the same f_k in every program variant (no contraction into FMAs).
    precise float f = max(0.0, dot(n, e.xyz));
    return f;
}

void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    precise float f = contribution(pix);
#if OUTPUT_MODE == 0
    out0 = vec4(f, 0.0, 0.0, 0.0);
#elif OUTPUT_MODE == 1
    out0 = vec4(f * inv_scale / 255.0, 0.0, 0.0, 0.0);
#else
    precise float scaled = f * inv_scale;
    uint q = uint(floor(scaled + 0.5));
#if OUTPUT_MODE == 2
    out0 = vec4(float(q) / 255.0, 0.0, 0.0, 0.0);
#else
    uint mask = (1u << uint(SLICE_BITS)) - 1u;
    vec4 s0 = vec4(float(q & mask), float((q >> uint(SLICE_BITS)) & mask),
                   float((q >> uint(2 * SLICE_BITS)) & mask), float((q >> uint(3 * SLICE_BITS)) & mask));
    out0 = s0 / 255.0;
#if SLICE_TARGETS > 1
    vec4 s1 = vec4(float((q >> uint(4 * SLICE_BITS)) & mask), float((q >> uint(5 * SLICE_BITS)) & mask),
                   float((q >> uint(6 * SLICE_BITS)) & mask), float((q >> uint(7 * SLICE_BITS)) & mask));
    out1 = s1 / 255.0;
#endif
#endif
#endif
}
#endif
