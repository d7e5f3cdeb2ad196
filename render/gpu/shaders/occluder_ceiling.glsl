// Occluder ceiling of every receiver texel (Renderer.occluder_ceilings): the sine of the highest
// elevation at which the receiver can see a part of the boxes that hold every occluder, over the
// whole circle of azimuths (row wedge_count) and within each azimuth wedge (rows 0 ..
// wedge_count - 1). A sky direction above it meets no occluder, so needs no shadow-map lookup.
//
// The lookups see the receiver from p + n·s for normal offsets s in [offset, offset + grow]
// (probes clear of every surface: [0, offset + grow]): seen from the smallest, each box is
// grown towards −n by the spread (its bounds then hold the box seen from any of them: a
// receiver on a roof stays above its own box). A box that does not rise above the receiver, or lies wholly behind the
// receiver's plane, is never met by a ray leaving the receiver upwards through its front (with
// keep_behind, for cones that reach behind it, only the first counts); any other box is seen at
// most at atan(rise / horizontal distance to its footprint) (90° from inside its footprint). A
// ray whose azimuth lies in a wedge (less than half a turn) meets a box only if the footprint
// reaches between the wedge's two edge directions: one wholly beyond either edge is left out.
#if defined COMPUTE_SHADER
layout(local_size_x = 64) in;

uniform sampler2D receiver_position;   // xyz, w = 1 where a receiver exists
uniform sampler2D receiver_normal;
uniform ivec2 receiver_size;
layout(std430, binding = 2) readonly buffer Texels { uint texel_of[]; };   // the receivers' texel indices
uniform int count;           // receivers (entries of texel_of) in this dispatch
uniform bool keep_behind;    // count boxes behind the receiver's plane too (a blocker search's cones cross it)
uniform vec4 box[2 * MAX_OCCLUDER_BOXES];   // lower and upper corners [m]
uniform int box_count;
// Edge directions e = (sin φ, cos φ) of each wedge's start (xy) and end (zw), φ = atan2(x, y).
uniform vec4 wedge[MAX_WEDGES];
uniform int wedge_count;
// Per (wedge w, box b) at w * MAX_OCCLUDER_BOXES + b: the least cross2(start, c) and the largest
// cross2(end, c) over the box's footprint corners c (x, y).
layout(std140, binding = 1) uniform WedgeBoxes { vec4 wedge_box[MAX_WEDGES * MAX_OCCLUDER_BOXES]; };
uniform float offset;        // the receiver is seen from its (smallest) normal offset [m]
uniform float grow;          // [m] the spread of the offsets above the smallest
// Probes: receiver_normal.w is the probe's clearance [m]. One clear of every surface by more than
// clear_beyond may have less than its full offset, down to none (visibility.glsl).
uniform bool probe_clearance;
uniform float clear_beyond;  // [m]
uniform float slack;         // [m] rounding allowance of the edge tests
layout(std430, binding = 0) writeonly buffer Ceilings { float ceilings[]; };   // row-major: row × count

// cross2(e, v) > 0 where v lies anticlockwise of e.
float cross2(vec2 e, vec2 v) { return e.x * v.y - e.y * v.x; }

void main() {
    int at = int(gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x + gl_GlobalInvocationID.x);
    if (at >= count) return;
    int index = int(texel_of[at]);
    ivec2 pix = ivec2(index % receiver_size.x, index / receiver_size.x);
    vec4 p = texelFetch(receiver_position, pix, 0);
    vec4 normal_clearance = texelFetch(receiver_normal, pix, 0);
    vec3 n = normal_clearance.xyz;
    bool clear = probe_clearance && normal_clearance.w > clear_beyond;
    vec3 q = p.xyz + n * (clear ? 0.0 : offset);
    float spread = clear ? offset + grow : grow;
    vec3 below = max(n, vec3(0.0)) * spread, above = max(-n, vec3(0.0)) * spread;
    float sine[MAX_OCCLUDER_BOXES];
    float whole = 0.0;
    for (int b = 0; b < box_count; ++b) {
        vec3 lo = box[2 * b].xyz - below;
        vec3 hi = box[2 * b + 1].xyz + above;
        float rise = hi.z - q.z;
        vec3 ahead = mix(lo, hi, greaterThan(n, vec3(0.0)));   // the corner farthest in front of the plane
        vec2 gap = max(max(lo.xy - q.xy, q.xy - hi.xy), vec2(0.0));
        bool in_front = keep_behind || dot(n, ahead - q) > 0.0;
        sine[b] = rise > 0.0 && in_front ? rise / sqrt(rise * rise + dot(gap, gap)) : 0.0;
        whole = max(whole, sine[b]);
    }
    ceilings[wedge_count * count + at] = whole;
    for (int w = 0; w < wedge_count; ++w) {
        // cross2(e, c − q) = cross2(e, c) − cross2(e, q): beyond the start edge when positive for
        // every corner, beyond the end edge when negative for every corner
        float from_start = cross2(wedge[w].xy, q.xy) + slack;
        float from_end = cross2(wedge[w].zw, q.xy) - slack;
        float best = 0.0;
        for (int b = 0; b < box_count; ++b) {
            vec2 reach = wedge_box[w * MAX_OCCLUDER_BOXES + b].xy;
            if (reach.x <= from_start && reach.y >= from_end) best = max(best, sine[b]);
        }
        ceilings[w * count + at] = best;
    }
}
#endif
