// `float` mode: E += sum_k H_k * max(0, n . V_k) in float32 (compensated summation), for every
// receiver. Visibility is read one 32-bit word (32 elements) at a time.
#if defined COMPUTE_SHADER
layout(local_size_x = 8, local_size_y = 8) in;

// V_k.xyz = irradiance vector [lx] of the segment's k-th element (its visibility slot is k).
layout(std140, binding = 0) uniform Elements { vec4 elements[MAX_ELEMENTS]; };
layout(std430, binding = 1) readonly buffer Visibility { uint visibility[]; };
layout(std430, binding = 2) buffer Illuminance { float illuminance[]; };

uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform ivec2 receiver_size;
uniform int element_count;
uniform bool slotted;          // false: every element of the segment is visible (no shadow map)

void main() {
    ivec2 pix = ivec2(gl_GlobalInvocationID.xy);
    if (pix.x >= receiver_size.x || pix.y >= receiver_size.y) return;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    if (texelFetch(receiver_position, pix, 0).w < 0.5) return;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    precise float total = illuminance[index];
    precise float compensation = 0.0;
    for (int k0 = 0; k0 < element_count; k0 += 32) {
        uint bits = slotted ? visibility[(k0 >> 5) * count + index] : 0xffffffffu;
        int k1 = min(element_count, k0 + 32);
        for (int k = k0; bits != 0u && k < k1; ++k, bits >>= 1) {
            if ((bits & 1u) == 0u) continue;
            float f = max(0.0, dot(n, elements[k].xyz));
            // Kahan summation: the float32 error stays near one rounding, not n of them.
            precise float y = f - compensation;
            precise float t = total + y;
            compensation = (t - total) - y;
            total = t;
        }
    }
    illuminance[index] = total;
}
#endif
