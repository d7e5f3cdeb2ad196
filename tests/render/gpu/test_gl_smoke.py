"""CI has real GL: draw one triangle on the EGL context and read it back."""
import numpy as np


def test_triangle_reads_back(ctx):
    prog = ctx.program(
        vertex_shader="#version 330\nin vec2 p; void main(){ gl_Position = vec4(p, 0.0, 1.0); }",
        fragment_shader="#version 330\nout vec4 c; void main(){ c = vec4(1.0, 0.5, 0.25, 1.0); }",
    )
    vbo = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], dtype="f4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "2f", "p")])
    fbo = ctx.simple_framebuffer((8, 8), components=4, dtype="f4")
    fbo.use()
    fbo.clear(0, 0, 0, 0)
    vao.render()
    img = np.frombuffer(fbo.read(components=4, dtype="f4"), dtype="f4").reshape(8, 8, 4)
    np.testing.assert_allclose(img[..., :3], np.broadcast_to([1.0, 0.5, 0.25], (8, 8, 3)))
    ctx.detect_framebuffer(0).use()  # never release the bound framebuffer: moderngl would rebind it
    for obj in (vao, vbo, fbo, prog):
        obj.release()
