// `float` mode: E += sum_k H_k * max(0, n . V_k) in float32 (compensated summation), for every
// receiver. Visibility is read one 32-bit word (32 elements) at a time.
//
// A receiver whose normal is one of the table normals (receiver_class >= 0) starts from its
// normal's sum over the whole segment, class_total, and reads only the words that the visibility
// pass flagged as holding an element not seen (visibility.glsl's hidden_words): from each it takes
// off its hidden elements, or (fewer seen than hidden) the word's sum class_word_sum, adding back
// its seen ones. At 5° a courtyard receiver has 41 words, of which about 4 are flagged.
//
// Any other receiver reads every word, with a word shortcut (exact up to rounding): when every
// V_k of a word lies in front of the receiver (a lower bound of n . V_k / |V_k| from the box
// around the word's unit directions is >= 0), then max(0, n . V_k) = n . V_k, so a fully visible
// word adds n . (sum of its V_k) in one term, and a mostly visible word adds that term and
// subtracts its few hidden elements. Zero words are skipped.
#if defined COMPUTE_SHADER
layout(local_size_x = 8, local_size_y = 8) in;
// Margin on the facing test for the float32 arithmetic of the bound.
const float MIN_FACING = 1e-6;

// V_k.xyz = irradiance vector [lx] of the segment's k-th element (its visibility slot is k).
layout(std140, binding = 0) uniform Elements { vec4 elements[MAX_ELEMENTS]; };
// Per word of 32 elements: the sum of its V_k, and the box [low, high] around its unit directions.
layout(std140, binding = 3) uniform Words {
    vec4 word_sum[MAX_ELEMENTS / 32];
    vec4 word_low[MAX_ELEMENTS / 32];
    vec4 word_high[MAX_ELEMENTS / 32];
};
layout(std430, binding = 1) readonly buffer Visibility { uint visibility[]; };
layout(std430, binding = 2) buffer Illuminance { float illuminance[]; };
// The Kahan compensation, carried from one segment's pass to the next.
layout(std430, binding = 4) buffer Compensation { float carried[]; };
// Per receiver and 32 words, a bit per word with a hidden element (at (w >> 5) * receivers + texel).
layout(std430, binding = 5) readonly buffer HiddenWords { uint hidden_words[]; };
// Per (table normal m, word w) at m * word_count + w, four to a vec4: the sum of max(0, n_m . V_k)
// over the word.
layout(std140, binding = 2) uniform ClassWordSums { vec4 class_word_sum[MAX_ELEMENTS / 32 * TABLE_NORMALS / 4]; };
// Per table normal m, four to a vec4: the sum of max(0, n_m . V_k) over the whole segment.
uniform vec4 class_total[TABLE_NORMALS / 4];
uniform isampler2D receiver_class;   // per receiver, its table normal's index (-1: none)
uniform int word_count;        // words of this segment

uniform sampler2D receiver_position;
uniform sampler2D receiver_normal;
uniform ivec2 receiver_size;
uniform int element_count;
uniform bool slotted;          // false: every element of the segment is visible (no shadow map)

precise float total;
precise float compensation;

// Kahan summation: the float32 error stays near one rounding, not n of them.
void add(float value) {
    precise float y = value - compensation;
    precise float t = total + y;
    compensation = (t - total) - y;
    total = t;
}

uint word_bits(int k0) {
    int size = min(32, element_count - k0);
    return size == 32 ? 0xffffffffu : ((1u << uint(size)) - 1u);
}

// The segment's sum for table normal m, from its whole-segment sum and the flagged words.
void add_table_normal(int m, vec3 n, int index, int count) {
    add(class_total[m >> 2][m & 3]);
    for (int f0 = 0; slotted && f0 < word_count; f0 += 32) {
        for (uint flags = hidden_words[(f0 >> 5) * count + index]; flags != 0u; flags &= flags - 1u) {
            int word = f0 + findLSB(flags);
            int k0 = word << 5;
            uint all_bits = word_bits(k0);
            uint seen = visibility[word * count + index] & all_bits;
            uint hidden = all_bits ^ seen;
            // One loop over the fewer of the hidden and the seen elements (on a SIMD rasteriser
            // both arms of a branch run).
            bool take_hidden = bitCount(hidden) <= bitCount(seen);
            if (!take_hidden) {
                int at = m * word_count + word;
                add(-class_word_sum[at >> 2][at & 3]);
            }
            for (uint walk = take_hidden ? hidden : seen; walk != 0u; walk &= walk - 1u) {
                float term = max(0.0, dot(n, elements[k0 + findLSB(walk)].xyz));
                add(take_hidden ? -term : term);
            }
        }
    }
}

// The segment's sum for any normal, word by word.
void add_any_normal(vec3 n, int index, int count) {
    for (int k0 = 0; k0 < element_count; k0 += 32) {
        int word = k0 >> 5;
        uint all_bits = word_bits(k0);
        uint bits = slotted ? (visibility[word * count + index] & all_bits) : all_bits;
        if (bits == 0u) continue;
        vec3 a = n * word_low[word].xyz, b = n * word_high[word].xyz;
        if (dot(min(a, b), vec3(1.0)) >= MIN_FACING) {
            int size = bitCount(all_bits);
            int hidden = size - bitCount(bits);
            if (2 * hidden < size) {
                add(dot(n, word_sum[word].xyz));
                for (uint h = all_bits & ~bits; h != 0u; h &= h - 1u)
                    add(-max(0.0, dot(n, elements[k0 + findLSB(h)].xyz)));
                continue;
            }
        }
        for (; bits != 0u; bits &= bits - 1u) add(max(0.0, dot(n, elements[k0 + findLSB(bits)].xyz)));
    }
}

void main() {
    ivec2 pix = ivec2(gl_GlobalInvocationID.xy);
    if (pix.x >= receiver_size.x || pix.y >= receiver_size.y) return;
    int index = pix.y * receiver_size.x + pix.x;
    int count = receiver_size.x * receiver_size.y;
    if (texelFetch(receiver_position, pix, 0).w < 0.5) return;
    vec3 n = texelFetch(receiver_normal, pix, 0).xyz;
    int normal_row = texelFetch(receiver_class, pix, 0).r;
    total = illuminance[index];
    compensation = carried[index];
    if (normal_row >= 0) add_table_normal(normal_row, n, index, count);
    else add_any_normal(n, index, count);
    illuminance[index] = total;
    carried[index] = compensation;
}
#endif
