// Depth-only pass of the orthographic shadow maps of a batch of sky elements, each into its tile
// of the atlas, one instance per tile (one draw call per batch, not one per element).
// WINDOWED: one instance per window instead, a rectangle of an element's tile (the texels sparse
// probes read): the occluders are clipped to it. With CLEAR_WINDOWS the instance is the window's
// own rectangle at the far plane (drawn with depth test "always": the windows' depth clear, in one
// draw instead of one glClear per window).
#if defined VERTEX_SHADER
layout(std140, binding = 0) uniform LightMatrices { mat4 light_matrices[MAX_BATCH]; };
// Tile of each instance: (x0, y0) its origin and (w, h) its size, in atlas NDC units.
layout(std140, binding = 1) uniform Tiles { vec4 tiles[MAX_BATCH]; };
out float gl_ClipDistance[4];
#if defined WINDOWED
// Per window: its rectangle (x0, y0, x1, y1) in atlas NDC, and the tile (batch index) it lies in.
layout(std430, binding = 2) readonly buffer WindowRects { vec4 window_rect[]; };
layout(std430, binding = 3) readonly buffer WindowTiles { int window_tile[]; };
#else
uniform int first_tile;          // the tile of instance 0
#endif
#if !defined CLEAR_WINDOWS
in vec3 in_position;
#endif
void main() {
#if defined CLEAR_WINDOWS
    // Two triangles over the window's rectangle, at depth 1 (the far plane).
    vec4 r = window_rect[gl_InstanceID];
    int corner = gl_VertexID < 3 ? gl_VertexID : gl_VertexID - 2;     // 0 1 2, 1 2 3
    vec2 p = vec2((corner & 1) == 0 ? r.x : r.z, (corner & 2) == 0 ? r.y : r.w);
    for (int i = 0; i < 4; ++i) gl_ClipDistance[i] = 1.0;
    gl_Position = vec4(p, 1.0, 1.0);
#else
#if defined WINDOWED
    int tile = window_tile[gl_InstanceID];
#else
    int tile = first_tile + gl_InstanceID;
#endif
    vec4 clip = light_matrices[tile] * vec4(in_position, 1.0);   // orthographic: w = 1
    vec4 t = tiles[tile];
    vec2 p = t.xy + (clip.xy * 0.5 + 0.5) * t.zw;                // placed in the tile of the atlas
#if defined WINDOWED
    // Clipped to the window (inside its tile: what a scissor to the window would keep).
    vec4 r = window_rect[gl_InstanceID];
    gl_ClipDistance[0] = p.x - r.x;
    gl_ClipDistance[1] = r.z - p.x;
    gl_ClipDistance[2] = p.y - r.y;
    gl_ClipDistance[3] = r.w - p.y;
#else
    // Clipped to the tile's own map (what a per-tile viewport would clip).
    gl_ClipDistance[0] = 1.0 + clip.x;
    gl_ClipDistance[1] = 1.0 - clip.x;
    gl_ClipDistance[2] = 1.0 + clip.y;
    gl_ClipDistance[3] = 1.0 - clip.y;
#endif
    gl_Position = vec4(p, clip.z, 1.0);
#endif
}
#elif defined FRAGMENT_SHADER
void main() {}
#endif
