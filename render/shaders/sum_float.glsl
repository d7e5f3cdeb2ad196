// `float` mode: E += sum_k H_k * max(0, n . V_k) in float32, for every receiver.
#if defined COMPUTE_SHADER
layout(local_size_x = 8, local_size_y = 8) in;

// V_k.xyz = irradiance vector [lx]; w = visibility slot (bit index in `visibility`), -1 = always visible.
layout(std430, binding = 0) readonly buffer Elements { vec4 elements[]; };
layout(std430, binding = 1) readonly buffer Visibility { uint visibility[]; };
layout(std430, binding = 2) buffer Illuminance { float illuminance[]; };

uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform ivec2 receiver_size;
uniform int element_count;

void main() {
    ivec2 pix = ivec2(gl_GlobalInvocationID.xy);
    if (pix.x >= receiver_size.x || pix.y >= receiver_size.y) return;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    if (texelFetch(receiver_position, pix, 0).w < 0.5) return;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    float total = 0.0;
    for (int k = 0; k < element_count; ++k) {
        vec4 e = elements[k];
        float f = max(0.0, dot(n, e.xyz));
        if (f == 0.0) continue;
        int slot = int(e.w);
        if (slot >= 0 && ((visibility[(slot >> 5) * count + index] >> uint(slot & 31)) & 1u) == 0u) continue;
        total += f;
    }
    illuminance[index] += total;
}
#endif
