// Visibility H_k of a batch of sky elements for every receiver texel, one bit per element.
// Each invocation handles one receiver and every element of the batch.
#if defined COMPUTE_SHADER
layout(local_size_x = 8, local_size_y = 8) in;

struct LightFrame {
    vec4 u_u0;          // light-space x axis, and its lower bound [m]
    vec4 v_v0;          // light-space y axis, and its lower bound [m]
    vec4 d_near;        // unit direction towards the sky element, depth of the near plane [m]
    vec4 inv_extent;    // 1/(u1-u0), 1/(v1-v0), far-near [m], texel size [m]
    vec4 tile;          // tile origin in the atlas [texels] (x, y), tile size [texels], unused
};
layout(std140, binding = 0) uniform LightFrames { LightFrame frames[MAX_BATCH]; };
layout(std430, binding = 1) buffer Visibility { uint visibility[]; };

uniform sampler2D receiver_position;   // xyz, w = 1 where a receiver exists
uniform sampler2D receiver_normal;     // unit normal of the receiver
uniform sampler2D shadow_atlas;        // depth in [0, 1]; 1 = nothing drawn
uniform ivec2 receiver_size;
uniform int batch_count;               // elements in this batch
uniform int first_slot;                // visibility slot (bit index) of the batch's first element
uniform float normal_offset_texels;
uniform float depth_bias_texels;

bool lit(LightFrame f, vec3 p, vec3 n) {
    vec3 d = f.d_near.xyz;
    float texel = f.inv_extent.w;
    float cos_angle = clamp(abs(dot(n, d)), 0.05, 1.0);
    // Normal offset and a slope-scaled depth bias, both in units of this map's texel size.
    vec3 q = p + n * (normal_offset_texels * texel);
    vec2 uv = vec2((dot(q, f.u_u0.xyz) - f.u_u0.w) * f.inv_extent.x,
                   (dot(q, f.v_v0.xyz) - f.v_v0.w) * f.inv_extent.y);
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThanEqual(uv, vec2(1.0)))) return true;
    ivec2 texel_index = ivec2(f.tile.xy) + ivec2(uv * f.tile.z);
    float stored = texelFetch(shadow_atlas, texel_index, 0).r;
    if (stored >= 1.0) return true;
    float occluder_depth = f.d_near.w + stored * f.inv_extent.z;
    float receiver_depth = -dot(q, d);
    float slope = sqrt(1.0 - cos_angle * cos_angle) / cos_angle;
    float bias = texel * depth_bias_texels * (1.0 + min(slope, 3.0));
    return receiver_depth <= occluder_depth + bias;
}

void store(int word, int index, int count, uint bits, bool merge) {
    int at = word * count + index;
    visibility[at] = merge ? (visibility[at] | bits) : bits;
}

void main() {
    ivec2 pix = ivec2(gl_GlobalInvocationID.xy);
    if (pix.x >= receiver_size.x || pix.y >= receiver_size.y) return;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    vec4 p = texelFetch(receiver_position, pix, 0);
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    bool valid = p.w > 0.5;
    // Bits of a word split across two batches are merged with what the first batch stored.
    int word = first_slot >> 5;
    bool merge = (first_slot & 31) != 0;
    uint bits = 0u;
    for (int k = 0; k < batch_count; ++k) {
        int slot = first_slot + k;
        if ((slot >> 5) != word) {
            store(word, index, count, bits, merge);
            word = slot >> 5;
            merge = false;
            bits = 0u;
        }
        // Elements behind the receiver's surface contribute nothing: no lookup needed.
        if (valid && (dot(n, frames[k].d_near.xyz) <= 0.0 || lit(frames[k], p.xyz, n))) bits |= (1u << uint(slot & 31));
    }
    store(word, index, count, bits, merge);
}
#endif
