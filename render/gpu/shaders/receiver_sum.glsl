// Per-receiver maps (docs/design.md §9): the sky integrated over each receiver's open texels,
// E = sum_t open_t * L(w_t) * max(0, n . Phi_t), and the stated bound, the same sum over the
// texels on an open/blocked edge (a 4-neighbour of the other kind within its window or tile).
//
// A receiver's region of the id target is 3R x R texels: the 'up' window (R x R) at x in [0, R),
// then the north and east halves (R x R/2, one above the other) at x in [R, 2R), south and west
// at x in [2R, 3R) (render/gpu/receiver_maps.py). One invocation walks one row of one TILE x TILE
// tile (no shared memory, no barriers: llvmpipe runs those slowly) and writes its two partial
// sums; the host adds them per tile in float64.
//
// REFINED: the tiles an edge crosses, each drawn again at REFINE x REFINE sub-texels per texel
// into its own square of the refined target. A sub-texel's weight is the midpoint rule
// max(0, n . w) h^2 / r^3 on the face plane (r^2 = 1 + s^2 + t^2), its luminance its texel's.
#if defined COMPUTE_SHADER
layout(local_size_x = 64) in;
uniform usampler2D face_ids;     // base: the batch's id target (receiver i at rows [i R, (i + 1) R)); refined: the refined target
uniform int resolution;          // R
layout(std430, binding = 0) readonly buffer Normals { vec4 normals[]; };
// Per invocation: the sky over its open texels and over its edge texels [lx], and the same two
// sums with L = 1 [sr] (the geometry alone: the refinement chooses its tiles by these, so that
// the kept maps are refined the same under any sky).
layout(std430, binding = 1) writeonly buffer Partials { vec4 partials[]; };
uniform sampler2D texel_luminance;   // L(w_t) [cd/m2] in one receiver's layout (3R x R)
#if defined REFINED
uniform ivec4 window_rect[5];        // (x, y, columns, rows) of each window in the region
uniform vec3 window_along[5];
uniform vec3 window_right[5];
uniform vec3 window_up[5];
uniform float window_t_low[5];
uniform int tiles_per_row;           // refined squares in a row of the refined target
// Per refined tile: (receiver, window, the tile's first texel x, y in the region).
layout(std430, binding = 2) readonly buffer Tiles { ivec4 tiles[]; };
const int SIDE = TILE * REFINE;
#else
uniform sampler2D texel_vectors;     // Phi_t [sr] in one receiver's layout (3R x R), rgb
uniform int first_receiver;      // the batch's first receiver in the normals
const int SIDE = TILE;
#endif

void main() {
    int row = int(gl_GlobalInvocationID.x);
    int item = int(gl_GlobalInvocationID.y);
#if defined REFINED
    if (row >= SIDE) return;
    ivec4 tile = tiles[item];
    int receiver = tile.x;
    int w = tile.y;
    ivec2 origin = ivec2((item % tiles_per_row) * SIDE, (item / tiles_per_row) * SIDE);
    int x_low = origin.x, x_high = origin.x + SIDE, y_low = origin.y, y_high = origin.y + SIDE;
    int y = origin.y + row;
    int x0 = origin.x;
    ivec4 rect = window_rect[w];
    float h = 2.0 / float(resolution) / float(REFINE);
    float s0 = -1.0 + float(tile.z - rect.x) * 2.0 / float(resolution);
    float t = window_t_low[w] + float(tile.w - rect.y) * 2.0 / float(resolution) + (float(row) + 0.5) * h;
    int base = 0;
    vec3 n = normals[receiver].xyz;
#else
    int tiles_per_row = 3 * resolution / TILE;
    if (row >= resolution * tiles_per_row) return;
    int y = row / tiles_per_row;
    int x0 = (row % tiles_per_row) * TILE;
    int receiver = item;
    // the window holding the run: its rows [y_low, y_high) and columns [x_low, x_high)
    int x_low = (x0 / resolution) * resolution;
    int x_high = x_low + resolution;
    int half_rows = resolution / 2;
    int y_low = x_low == 0 ? 0 : (y < half_rows ? 0 : half_rows);
    int y_high = x_low == 0 ? resolution : y_low + half_rows;
    int base = receiver * resolution;
    y_low += base;
    y_high += base;
    y += base;
    vec3 n = normals[first_receiver + receiver].xyz;
#endif
    vec4 sum = vec4(0.0);
    bool here = texelFetch(face_ids, ivec2(x0, y), 0).r != 0u;
    bool left = x0 > x_low ? texelFetch(face_ids, ivec2(x0 - 1, y), 0).r != 0u : here;
    for (int x = x0; x < x0 + SIDE; ++x) {
        bool right = x + 1 < x_high ? texelFetch(face_ids, ivec2(x + 1, y), 0).r != 0u : here;
#if defined REFINED
        float s = s0 + (float(x - x0) + 0.5) * h;
        vec3 d = window_along[w] + s * window_right[w] + t * window_up[w];
        float r2 = dot(d, d);
        float weight = max(0.0, dot(n, d)) * h * h / (r2 * r2);   // (n . d / r) h^2 / r^3
        ivec2 texel = ivec2(tile.z + (x - x0) / REFINE, tile.w + row / REFINE);
#else
        float weight = max(0.0, dot(n, texelFetch(texel_vectors, ivec2(x, y - base), 0).rgb));
        ivec2 texel = ivec2(x, y - base);
#endif
        if (weight > 0.0) {
            bool edge = left != here || right != here;
            if (!edge && y + 1 < y_high) edge = (texelFetch(face_ids, ivec2(x, y + 1), 0).r != 0u) != here;
            if (!edge && y > y_low) edge = (texelFetch(face_ids, ivec2(x, y - 1), 0).r != 0u) != here;
            float value = weight * texelFetch(texel_luminance, texel, 0).r;
            sum += vec4(here ? 0.0 : value, edge ? value : 0.0, edge ? weight : 0.0, here ? 0.0 : weight);
        }
        left = here;
        here = right;
    }
    partials[item * int(gl_NumWorkGroups.x) * 64 + row] = sum;
}
#endif
