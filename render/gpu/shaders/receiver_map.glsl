// Per-receiver maps (docs/design.md §9): the occluders seen in perspective from one receiver,
// through one window of its hemicube (sky_models/hemicube.py) or a narrow window around the
// sun. Each texel keeps the nearest face's id + 1 (0: open sky); depth-tested, so the ids are
// the faces a receiver sees (its form factors), and any id means the sky is blocked there.
#if defined VERTEX_SHADER
uniform mat4 view_projection;   // the window's perspective, the receiver at the origin
uniform vec3 eye;               // the receiver [m]
in vec3 in_position;
void main() {
    // relative to the eye in float32 before the projection: millimetres stay millimetres
    gl_Position = view_projection * vec4(in_position - eye, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform uint first_face;        // the id of this draw's first triangle (a draw restarts gl_PrimitiveID)
out uint face_id;
void main() {
    face_id = first_face + uint(gl_PrimitiveID) + 1u;
}
#endif
