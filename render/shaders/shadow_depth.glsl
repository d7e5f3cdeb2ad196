// Depth-only pass of one sky element's orthographic shadow map (a tile of the atlas).
#if defined VERTEX_SHADER
uniform mat4 light_matrix;
in vec3 in_position;
void main() {
    gl_Position = light_matrix * vec4(in_position, 1.0);
}
#elif defined FRAGMENT_SHADER
void main() {}
#endif
