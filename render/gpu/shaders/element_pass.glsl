// One sky element drawn over every receiver into an 8-bit target with additive blending
// (modes `naive8`, `accum`, `bits`; docs/design.md §3). The contribution f_k = H_k max(0, n.V_k) is
// quantised as q_k = floor(f_k * inv_scale + 0.5); OUTPUT_MODE selects what is written:
//   0: f_k itself (float target; used to check the planner's arithmetic on the CPU)
//   1: f_k * inv_scale / 255 into UNORM8 (naive8: the hardware rounds every contribution)
//   2: q_k / 255 into UNORM8 (accum: 8 bits per element, then accumulated)
//   3: the slices of q_k, SLICE_BITS bits each, into the RGBA channels of SLICE_TARGETS targets
//      per group, for up to GROUPS_PER_PASS groups at once (render target g * SLICE_TARGETS + t):
//      each group's slices summed over its elements [group_first[g], + group_count[g]) (the planner
//      proved every channel sum <= 255, so the 8-bit target holds it exactly). Words of hidden
//      elements are skipped whole. A receiver whose normal is one of the table's normals
//      (receiver_class >= 0) reads its q_k's slices from slice_table instead of forming them: it
//      starts from the whole group's slice sums (the table's running sums) and reads only the
//      visibility words that the visibility pass flagged as holding an element not seen
//      (visibility.glsl's hidden_words); from each such word's run of the group's elements it
//      takes off the fewer of its hidden elements, or the run's sum with its seen ones added back.
//      The slices are packed one per byte: every partial sum is a subset of the group, <= 255 per
//      channel, so bytes never carry or borrow. The same integers, fewer operations.
//   4: q_k for element x and table normal y into a uint target (the table's source, same f_k)
#if defined VERTEX_SHADER
void main() {
    // A full-screen triangle.
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#elif defined FRAGMENT_SHADER
// V_k.xyz = irradiance vector [lx]; w = visibility slot (bit index), -1 = always visible.
layout(std140, binding = 0) uniform Elements { vec4 elements[MAX_ELEMENTS]; };
layout(std430, binding = 1) readonly buffer Visibility { uint visibility[]; };
#if OUTPUT_MODE == 3
// Per receiver and 32 words, a bit per word with a hidden element (at (w >> 5) * receivers + texel).
layout(std430, binding = 5) readonly buffer HiddenWords { uint hidden_words[]; };
#endif

uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform ivec2 receiver_size;
uniform float inv_scale;      // 1 / s [1/lx]
#if OUTPUT_MODE == 3
uniform int group_first[GROUPS_PER_PASS];   // the groups of this pass, within this segment
uniform int group_count[GROUPS_PER_PASS];   // 0: no group (its targets get zeros)
uniform bool slotted;                       // false: every element of the segment is visible
// Texel (element k, table normal m): the packed slices of q_k summed from its group's first
// element up to k (xy: slices 0-3, 4-7), and those of q_k alone (zw). Textures, not storage
// buffers: on llvmpipe a texel fetch at a per-pixel index costs less than a buffer read.
uniform usampler2D slice_table;
uniform isampler2D receiver_class;          // per receiver, its table normal's index (-1: none)
layout(location = 0) out vec4 slice_sums[GROUPS_PER_PASS * SLICE_TARGETS];
#elif OUTPUT_MODE == 4
uniform vec4 table_normal[TABLE_NORMALS];
layout(location = 0) out uint q_out;
#else
uniform int element_index;    // the element drawn
layout(location = 0) out vec4 out0;
#endif

float contribution(ivec2 pix, int element) {
    if (texelFetch(receiver_position, pix, 0).w < 0.5) return 0.0;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    vec4 e = elements[element];
    int slot = int(e.w);
    if (slot >= 0 && ((visibility[(slot >> 5) * count + index] >> uint(slot & 31)) & 1u) == 0u) return 0.0;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    // `precise`: the same f_k in every program variant (no contraction into FMAs).
    precise float f = max(0.0, dot(n, e.xyz));
    return f;
}

uint quantise(float f) {
    precise float scaled = f * inv_scale;
    return uint(floor(scaled + 0.5));
}

#if OUTPUT_MODE == 3
// Packed slice sums of the group's elements [lo, hi) (the group starts at first), for table normal m.
uvec2 run_sum(int m, int first, int lo, int hi) {
    uvec2 top = texelFetch(slice_table, ivec2(hi - 1, m), 0).xy;
    return lo == first ? top : top - texelFetch(slice_table, ivec2(lo - 1, m), 0).xy;
}

// Packed slice sums of the visible elements of the group [first, first + count).
uvec2 table_group_sum(int m, int first, int count, int index, int receivers) {
    int stop = first + count;
    if (count <= 0) return uvec2(0u);
    uvec2 sums = run_sum(m, first, first, stop);
    if (!slotted) return sums;
    int first_word = first >> 5, last_word = (stop - 1) >> 5;
    for (int f = first_word >> 5; f <= last_word >> 5; ++f) {
        // This entry's flags of the group's words only.
        int lo_bit = max(first_word - (f << 5), 0), hi_bit = min(last_word - (f << 5), 31);
        uint in_group = (hi_bit == 31 ? 0xFFFFFFFFu : ((1u << uint(hi_bit + 1)) - 1u)) & ~((1u << uint(lo_bit)) - 1u);
        for (uint flags = hidden_words[f * receivers + index] & in_group; flags != 0u; flags &= flags - 1u) {
            int word = (f << 5) + findLSB(flags);
            int lo = max(first, word << 5);
            int hi = min(stop, (word << 5) + 32);
            uint range = hi - lo == 32 ? 0xFFFFFFFFu : ((1u << uint(hi - lo)) - 1u) << uint(lo & 31);
            uint seen = visibility[word * receivers + index] & range;
            uint hidden = range ^ seen;
            // One loop over the fewer of the hidden and the seen elements (on a SIMD rasteriser
            // both arms of a branch run: two loops would cost both).
            bool take_hidden = bitCount(hidden) <= bitCount(seen);
            uint walk = take_hidden ? hidden : seen;
            if (!take_hidden) sums -= run_sum(m, first, lo, hi);
            for (; walk != 0u; walk &= walk - 1u) {
                uvec2 term = texelFetch(slice_table, ivec2((word << 5) + findLSB(walk), m), 0).zw;
                sums = take_hidden ? sums - term : sums + term;
            }
        }
    }
    return sums;
}
#endif

void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
#if OUTPUT_MODE == 4
    // `precise` and the same expressions as contribution() and the slice loop: the same q_k.
    precise float f = max(0.0, dot(table_normal[pix.y].xyz, elements[pix.x].xyz));
    q_out = quantise(f);
#elif OUTPUT_MODE == 0
    out0 = vec4(contribution(pix, element_index), 0.0, 0.0, 0.0);
#elif OUTPUT_MODE == 1
    out0 = vec4(contribution(pix, element_index) * inv_scale / 255.0, 0.0, 0.0, 0.0);
#elif OUTPUT_MODE == 2
    out0 = vec4(float(quantise(contribution(pix, element_index))) / 255.0, 0.0, 0.0, 0.0);
#else
    uint mask = (1u << uint(SLICE_BITS)) - 1u;
    uvec4 shifts = uvec4(0u, 1u, 2u, 3u) * uint(SLICE_BITS);
    vec4 p = texelFetch(receiver_position, pix, 0);
    // Same f_k as contribution(), with the receiver and each visibility word fetched once.
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    int normal_row = p.w > 0.5 ? texelFetch(receiver_class, pix, 0).r : -1;
    if (normal_row >= 0) {
        uvec4 bytes = uvec4(0u, 8u, 16u, 24u);
        for (int g = 0; g < GROUPS_PER_PASS; ++g) {
            uvec2 sums = table_group_sum(normal_row, group_first[g], group_count[g], index, count);
            slice_sums[g * SLICE_TARGETS] = vec4((uvec4(sums.x) >> bytes) & 255u) / 255.0;
#if SLICE_TARGETS > 1
            slice_sums[g * SLICE_TARGETS + 1] = vec4((uvec4(sums.y) >> bytes) & 255u) / 255.0;
#endif
        }
        return;
    }
    for (int g = 0; g < GROUPS_PER_PASS; ++g) {
        uvec4 sum0 = uvec4(0u);
        uvec4 sum1 = uvec4(0u);
        int end = p.w > 0.5 ? group_first[g] + group_count[g] : 0;
        int word = -1;
        uint bits = 0u;
        for (int k = group_first[g]; k < end; ++k) {
            vec4 e = elements[k];
            int slot = int(e.w);   // slotted segments: slot == k
            if (slot >= 0) {
                if ((slot >> 5) != word) {
                    word = slot >> 5;
                    bits = visibility[word * count + index];
                }
                if (bits == 0u) {  // nothing visible up to the end of this word
                    k += 31 - (slot & 31);
                    continue;
                }
                if (((bits >> uint(slot & 31)) & 1u) == 0u) continue;
            }
            precise float f = max(0.0, dot(n, e.xyz));
            uint q = quantise(f);
            sum0 += (uvec4(q) >> shifts) & mask;
#if SLICE_TARGETS > 1
            sum1 += (uvec4(q) >> (shifts + 4u * uint(SLICE_BITS))) & mask;
#endif
        }
        slice_sums[g * SLICE_TARGETS] = vec4(sum0) / 255.0;
#if SLICE_TARGETS > 1
        slice_sums[g * SLICE_TARGETS + 1] = vec4(sum1) / 255.0;
#endif
    }
#endif
}
#endif
