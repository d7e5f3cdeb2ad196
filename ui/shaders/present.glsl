// Draw the last display image (RGB8, row 0 at the top) letterboxed into the widget: one full-screen triangle.
#if defined VERTEX_SHADER
out vec2 v_uv;
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    v_uv = p;
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
in vec2 v_uv;
out vec4 f_colour;
uniform sampler2D image;
uniform vec4 rect;       // image placement in widget uv: (x0, y0, width, height), y up
uniform vec3 background;
void main() {
    vec2 uv = (v_uv - rect.xy) / rect.zw;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) {
        f_colour = vec4(background, 1.0);
        return;
    }
    f_colour = vec4(texture(image, vec2(uv.x, 1.0 - uv.y)).rgb, 1.0);
}
#endif
