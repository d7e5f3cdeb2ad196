// Visibility H_k of up to 32 sky elements (one word of bits) for the receivers of a queue, one
// bit per element (with PARTIAL_SEARCH, also whether a receiver may see the element only partly:
// partly_seen). Each invocation handles one receiver of the queue and every element of the word.
// Receivers left out of the queue keep the bits the buffer was filled with: all seen (their
// occluder ceiling lies below every element of the word), none seen partly, the word not flagged
// in hidden_words.
#if defined COMPUTE_SHADER
layout(local_size_x = 64) in;

struct LightFrame {
    vec4 u_u0;          // light-space x axis, and its lower bound [m]
    vec4 v_v0;          // light-space y axis, and its lower bound [m]
    vec4 d_near;        // unit direction towards the sky element, depth of the near plane [m]
    vec4 inv_extent;    // 1/(u1-u0), 1/(v1-v0), far-near [m], texel size [m]
    vec4 tile;          // tile origin in the atlas [texels] (x, y), tile size [texels], tan of the element's angular radius
    vec4 lowest;        // x: sine of the elevation of the lowest direction tested (the centre, or the foot of the search's cone)
};
layout(std140, binding = 0) uniform LightFrames { LightFrame frames[MAX_BATCH]; };
layout(std430, binding = 1) buffer Visibility { uint visibility[]; };
// Per receiver, a bit per word that holds an element not seen (word w: bit w & 31 of the receiver's
// (w >> 5)-th entry, at (w >> 5) * receivers + texel): the summations read only those words.
layout(std430, binding = 4) buffer HiddenWords { uint hidden_words[]; };
// A receiver's texel index and the sine of its occluder ceiling (occluder_ceiling.glsl): no
// occluder is seen above that elevation, so an element whose lowest direction lies above it is seen.
// Bound to the run's receivers: a window of the request's queue (VisibilityPass.chunks).
struct Receiver { uint texel; float ceiling; };
layout(std430, binding = 3) readonly buffer Queue { Receiver queue[]; };

uniform sampler2D receiver_position;   // xyz, w = 1 where a receiver exists
uniform sampler2D receiver_normal;     // unit normal of the receiver
uniform sampler2D shadow_atlas;        // depth in [0, 1]; 1 = nothing drawn
uniform ivec2 receiver_size;
uniform int queue_length;              // receivers in the window (all need this run)
uniform int slot_count;                // elements of this dispatch (≤ 32, within one word)
uniform int first_slot;                // visibility slot (bit index) of its first element
uniform int first_frame;               // the light frame of its first element
uniform float normal_offset_texels;
uniform float depth_bias_texels;
// Probes: receiver_normal.w is the receiver's clearance [m], its distance to the nearest face (up
// to two texels of the coarsest map: beyond, all the same here). Otherwise (camera views) every
// receiver lies on a surface.
uniform bool probe_clearance;

// The share of the normal offset a receiver at this clearance needs in a map of this texel size
// [m]: all of it on (or within a texel of) a surface, none from two texels away
// (OFFSET_FULL_TEXELS, OFFSET_NONE_TEXELS: render/gpu/resources.py).
float offset_share(float clearance, float texel) {
    return clamp((OFFSET_NONE_TEXELS - clearance / texel) / (OFFSET_NONE_TEXELS - OFFSET_FULL_TEXELS), 0.0, 1.0);
}

// Where a receiver reads an element's map: its texel (in the tile) and depth.
struct Lookup {
    vec2 texel;            // position in the tile [texels]
    float receiver_depth;  // depth of the offset receiver along the light direction [m]
    float cos_angle;       // |n·d|, clamped to [0.05, 1]
    float stored;          // depth in [0, 1] at the texel; 1 = nothing drawn (or outside the map)
};

Lookup look_up(LightFrame f, vec3 p, vec3 n, float clearance) {
    vec3 d = f.d_near.xyz;
    // Normal offset (and, in depth_bias, a slope-scaled depth bias) in units of this map's texel size.
    vec3 q = p + n * (normal_offset_texels * f.inv_extent.w * offset_share(clearance, f.inv_extent.w));
    vec2 uv = vec2((dot(q, f.u_u0.xyz) - f.u_u0.w) * f.inv_extent.x,
                   (dot(q, f.v_v0.xyz) - f.v_v0.w) * f.inv_extent.y);
    Lookup l;
    l.texel = uv * f.tile.z;
    l.receiver_depth = -dot(q, d);
    l.cos_angle = clamp(abs(dot(n, d)), 0.05, 1.0);
    l.stored = 1.0;
    if (all(greaterThanEqual(uv, vec2(0.0))) && all(lessThan(uv, vec2(1.0))))
        l.stored = texelFetch(shadow_atlas, ivec2(f.tile.xy) + ivec2(l.texel), 0).r;
    return l;
}

float occluder_depth(LightFrame f, float stored) {
    return f.d_near.w + stored * f.inv_extent.z;
}

// Slope-scaled depth bias [m] (computed only where something was drawn: it costs a sqrt).
float depth_bias(LightFrame f, Lookup l) {
    float slope = sqrt(1.0 - l.cos_angle * l.cos_angle) / l.cos_angle;
    return f.inv_extent.w * depth_bias_texels * (1.0 + min(slope, 3.0));
}

bool lit(LightFrame f, Lookup l) {
    if (l.stored >= 1.0) return true;
    return l.receiver_depth <= occluder_depth(f, l.stored) + depth_bias(f, l);
}

#if defined PARTIAL_SEARCH
layout(std430, binding = 2) buffer Partial { uint partial[]; };
uniform int search_steps;        // taps per side of the centre: (2·steps + 1)² at most
uniform float search_texels;     // largest search radius [texels]

// Depth in [0, 1] at a texel of the tile; -1 outside the map (unknown).
float stored_at(LightFrame f, vec2 texel) {
    if (any(lessThan(texel, vec2(0.0))) || any(greaterThanEqual(texel, vec2(f.tile.z)))) return -1.0;
    return texelFetch(shadow_atlas, ivec2(f.tile.xy) + ivec2(texel), 0).r;
}

// Whether some direction of the element, not only its centre, may be blocked where the centre is
// lit, or open where it is blocked: a blocker search in the element's map over the receiver's
// cone of directions, as in percentage-closer soft shadows (Fernando, "Percentage-closer soft
// shadows", SIGGRAPH 2005 sketch). A texel at lateral offset o [m] whose surface lies s [m] nearer
// the sky than the receiver is met by the receiver's direction d + o/s; the element spans
// directions up to tan α = f.tile.w from d. Centre lit: a surface with |o| ≤ s·tan α blocks part
// of the element. Centre blocked at distance s_c: a texel with |o| ≤ s_c·tan α where nothing lies
// above the receiver's depth (nothing drawn, or only surfaces behind it) lets part of it through.
// (A texel that only shows a surface deeper than the blocker's, but above the receiver, is not
// counted: the map cannot tell a hole in a roof from the roof's edge beyond which a wall blocks.)
bool partly_seen(LightFrame f, Lookup l, bool centre_lit) {
    float texel = f.inv_extent.w;
    float spread = f.tile.w;
    float centre_depth = occluder_depth(f, l.stored);
    float bias = depth_bias(f, l);
    float reach = l.receiver_depth - (centre_lit ? f.d_near.w : centre_depth);   // [m]
    float radius = min(reach * spread / texel, search_texels);                  // [texels]
    if (radius < 1.0) return false;
    int steps = int(min(float(search_steps), ceil(radius)));
    float stride = radius / float(steps);
    for (int i = -steps; i <= steps; ++i) {
        for (int j = -steps; j <= steps; ++j) {
            vec2 offset = vec2(i, j) * stride;                    // [texels]
            float lateral = length(offset) * texel;                // [m]
            if (lateral > reach * spread) continue;
            float stored = stored_at(f, l.texel + offset);
            if (stored < 0.0) continue;                            // outside the map: unknown
            float depth = occluder_depth(f, stored);
            bool blocks = stored < 1.0 && l.receiver_depth - depth > bias;
            if (centre_lit) {
                if (blocks && lateral <= (l.receiver_depth - depth) * spread) return true;
            } else if (!blocks) {
                return true;
            }
        }
    }
    return false;
}
#endif

void main() {
    uint at_queue = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x + gl_GlobalInvocationID.x;
    if (at_queue >= uint(queue_length)) return;
    Receiver r = queue[at_queue];
    int index = int(r.texel);
    ivec2 pix = ivec2(index % receiver_size.x, index / receiver_size.x);
    vec3 p = texelFetch(receiver_position, pix, 0).xyz;
    vec4 normal_clearance = texelFetch(receiver_normal, pix, 0);
    vec3 n = normal_clearance.xyz;
    float clearance = probe_clearance ? normal_clearance.w : 0.0;
    uint bits = 0u;
    uint partly = 0u;
    for (int i = 0; i < slot_count; ++i) {
        LightFrame f = frames[first_frame + i];
        uint bit = 1u << uint((first_slot & 31) + i);
        // Elements behind the receiver's surface contribute nothing, and those above every
        // occluder are seen: no lookup needed.
        if (dot(n, f.d_near.xyz) <= 0.0 || f.lowest.x > r.ceiling) {
            bits |= bit;
        } else {
            Lookup l = look_up(f, p, n, clearance);
            bool centre_lit = lit(f, l);
            if (centre_lit) bits |= bit;
#if defined PARTIAL_SEARCH
            if (partly_seen(f, l, centre_lit)) partly |= bit;
#endif
        }
    }
    // Only this dispatch's bits of the word change (a word can span two batches of maps).
    uint mine = (slot_count == 32 ? ~0u : (1u << uint(slot_count)) - 1u) << uint(first_slot & 31);
    int at = (first_slot >> 5) * receiver_size.x * receiver_size.y + index;
    visibility[at] = (visibility[at] & ~mine) | bits;
    if (bits != mine) {
        int word = first_slot >> 5;
        int flag_at = (word >> 5) * receiver_size.x * receiver_size.y + index;
        hidden_words[flag_at] |= 1u << uint(word & 31);
    }
#if defined PARTIAL_SEARCH
    partial[at] = (partial[at] & ~mine) | partly;
#endif
}
#endif
