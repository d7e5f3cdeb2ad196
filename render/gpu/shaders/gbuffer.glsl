// Receiver buffer of a camera view: world position, the normal facing the camera, and albedo.
// Output 0: (position.xyz, 1 where geometry was hit); output 1: (normal.xyz, albedo).
#if defined VERTEX_SHADER
uniform mat4 view_projection;
in vec3 in_position;
in vec3 in_normal;
in float in_albedo;
out vec3 v_position;
flat out vec3 v_normal;
out float v_albedo;
void main() {
    v_position = in_position;
    v_normal = in_normal;
    v_albedo = in_albedo;
    gl_Position = view_projection * vec4(in_position, 1.0);
}
#elif defined FRAGMENT_SHADER
uniform vec3 camera_position;
in vec3 v_position;
flat in vec3 v_normal;
in float v_albedo;
layout(location = 0) out vec4 out_position;
layout(location = 1) out vec4 out_normal;
void main() {
    // Surfaces are two-sided receivers: use the side that faces the camera.
    vec3 n = normalize(v_normal);
    if (dot(n, camera_position - v_position) < 0.0) n = -n;
    out_position = vec4(v_position, 1.0);
    out_normal = vec4(n, v_albedo);
}
#endif
