// Depth-only pass of the orthographic shadow maps of a batch of sky elements, each into its tile
// of the atlas, one instance per tile (one draw call per batch, not one per element).
#if defined VERTEX_SHADER
layout(std140, binding = 0) uniform LightMatrices { mat4 light_matrices[MAX_BATCH]; };
// Tile of each instance: (x0, y0) its origin and (w, h) its size, in atlas NDC units.
layout(std140, binding = 1) uniform Tiles { vec4 tiles[MAX_BATCH]; };
uniform int first_tile;          // the tile of instance 0
in vec3 in_position;
out float gl_ClipDistance[4];
void main() {
    int tile = first_tile + gl_InstanceID;
    vec4 clip = light_matrices[tile] * vec4(in_position, 1.0);   // orthographic: w = 1
    // Clipped to the tile's own map (what a per-tile viewport would clip)...
    gl_ClipDistance[0] = 1.0 + clip.x;
    gl_ClipDistance[1] = 1.0 - clip.x;
    gl_ClipDistance[2] = 1.0 + clip.y;
    gl_ClipDistance[3] = 1.0 - clip.y;
    // ...and placed in the tile of the atlas.
    vec4 t = tiles[tile];
    gl_Position = vec4(t.xy + (clip.xy * 0.5 + 0.5) * t.zw, clip.z, 1.0);
}
#elif defined FRAGMENT_SHADER
void main() {}
#endif
