// Add 8-bit targets (their integer values 0..255 per channel) into a float32 accumulator with
// additive blending: the high-precision buffer of modes `accum` and `bits`. Integer sums stay
// exact in float32 below 2^24 (at most 8 · 255 per pass here).
#if defined VERTEX_SHADER
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER
// GROUPS_PER_PASS sets of SLICE_TARGETS 8-bit targets (source g * SLICE_TARGETS + t), all added
// into the SLICE_TARGETS float32 targets.
uniform sampler2D sources[GROUPS_PER_PASS * SLICE_TARGETS];
layout(location = 0) out vec4 totals[SLICE_TARGETS];
void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    for (int t = 0; t < SLICE_TARGETS; ++t) {
        vec4 total = vec4(0.0);
        for (int g = 0; g < GROUPS_PER_PASS; ++g)
            total += floor(texelFetch(sources[g * SLICE_TARGETS + t], pix, 0) * 255.0 + 0.5);
        totals[t] = total;
    }
}
#endif
