// Add an 8-bit target (its integer values 0..255 per channel) into a float32 accumulator with
// additive blending: the high-precision buffer of modes `accum` and `bits`. Integer sums stay
// exact in float32 below 2^24.
#if defined VERTEX_SHADER
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform sampler2D source0;
layout(location = 0) out vec4 out0;
#if SLICE_TARGETS > 1
uniform sampler2D source1;
layout(location = 1) out vec4 out1;
#endif
void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    out0 = floor(texelFetch(source0, pix, 0) * 255.0 + 0.5);
#if SLICE_TARGETS > 1
    out1 = floor(texelFetch(source1, pix, 0) * 255.0 + 0.5);
#endif
}
#endif
