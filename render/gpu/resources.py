"""The GL context's shared resources: compiled programs, dispatches, and the limits the passes share.

Every pass of a render (receivers, occluders, shadow maps, visibility, summations) runs its
shaders through one :class:`Gpu`, which compiles each (shader, defines) once, injects the
constants the GLSL and the Python side must agree on, and parks the framebuffer binding before
GL objects are released.
"""
from __future__ import annotations

import hashlib

import moderngl
import numpy as np

from render.gpu.light_frames import OCCLUDER_BOXES
from render.gpu.programs import load_compute, load_program

MIB = 1 << 20
SSBO_LIMIT_BYTES = 128 * MIB          # GL_MAX_SHADER_STORAGE_BLOCK_SIZE on llvmpipe
MAX_TEXTURE = 16384
LOCAL_SIZE = 8
MAX_BATCH = 128                       # shadow maps per atlas (light frames in one uniform block)
MAX_ELEMENTS = 4096                   # elements per summation segment (one 64 KiB uniform block)
SLICE_TABLE_UNIT = 12                 # texture units of element_pass.glsl's slice table and classes (after the 8-bit sources)
TABLE_NORMALS = 64                    # receiver normals whose `bits` slices are tabulated (element_pass.glsl)
MAX_WEDGES = 64                       # distinct azimuth arcs of one visibility pass (occluder_ceiling.glsl)
GL_CLIP_DISTANCE0 = 0x3000

#: The normal offset of a probe (``visibility.glsl``) is kept in full while its clearance (distance
#: to the nearest face) is at most OFFSET_FULL_TEXELS texels of a map, and shrinks linearly to none
#: at OFFSET_NONE_TEXELS. The offset keeps a receiver's own surface from shadowing it through the
#: map's sampling (a texel's depth is its centre's, up to 0.71 texel aside); a surface farther than
#: that cannot, and the offset would only move the probe towards what stands above it (−5.6 % for a
#: probe 9 cm below a 2 cm louvre with texels up to 6 mm).
OFFSET_FULL_TEXELS = 1.0
OFFSET_NONE_TEXELS = 2.0

#: The blocker search for partly seen elements (``visibility.glsl``): at most (2·SEARCH_STEPS + 1)²
#: taps per receiver and element, over a radius of at most SEARCH_TEXELS texels.
SEARCH_STEPS = 4
SEARCH_TEXELS = 16.0

COMPUTE_SHADERS = ("visibility.glsl", "sum_float.glsl", "occluder_ceiling.glsl", "receiver_sum.glsl")


def shader_defines(name: str) -> dict:
    """The constants a shader shares with the Python side, as preprocessor defines."""
    defines: dict = {}
    if name in ("visibility.glsl", "shadow_depth.glsl"):
        defines["MAX_BATCH"] = MAX_BATCH
    if name == "visibility.glsl":
        defines["OFFSET_FULL_TEXELS"] = repr(float(OFFSET_FULL_TEXELS))
        defines["OFFSET_NONE_TEXELS"] = repr(float(OFFSET_NONE_TEXELS))
    if name in ("sum_float.glsl", "element_pass.glsl"):
        defines["MAX_ELEMENTS"] = MAX_ELEMENTS
    if name == "sum_float.glsl":
        defines["TABLE_NORMALS"] = TABLE_NORMALS
    if name == "occluder_ceiling.glsl":
        defines["MAX_OCCLUDER_BOXES"] = OCCLUDER_BOXES
        defines["MAX_WEDGES"] = MAX_WEDGES
    return defines


class Gpu:
    """One moderngl context's program cache and dispatch helpers."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._programs: dict = {}
        self._parking = None

    def program(self, name: str, **defines):
        """The program of shader ``name`` compiled with ``defines`` (kept for the next call)."""
        key = (name, tuple(sorted(defines.items())))
        if key not in self._programs:
            defines = {**shader_defines(name), **defines}
            load = load_compute if name in COMPUTE_SHADERS else load_program
            self._programs[key] = load(self.ctx, name, defines)
        return self._programs[key]

    def park(self) -> None:
        """Bind framebuffer 0 before releasing a bound framebuffer.

        moderngl rebinds the last bound framebuffer after creating another; binding a deleted
        framebuffer is GL_INVALID_OPERATION.
        """
        if self._parking is None:
            self._parking = self.ctx.detect_framebuffer(0)
        self._parking.use()

    def dispatch(self, program, size: tuple[int, int]) -> None:
        """Run a compute shader over the receivers, then make its storage writes visible.

        The next pass reads them (visibility bits, running sums) in a shader, and buffer reads
        follow: GL needs glMemoryBarrier for both (llvmpipe is synchronous; a GPU is not).
        """
        program.run(*grid_groups(size))
        self.ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.BUFFER_UPDATE_BARRIER_BIT)

    def dispatch_linear(self, program, count: int) -> None:
        """Run a compute shader over ``count`` items (64 per group, in rows of at most 65 535
        groups; the shader forms its index from gl_NumWorkGroups)."""
        groups = -(-count // 64)
        width = min(groups, 65535)
        program.run(width, -(-groups // width), 1)
        self.ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.BUFFER_UPDATE_BARRIER_BIT)

    def groups_per_pass(self, slices: int) -> int:
        """`bits` groups one pass can sum: each takes ⌈S/4⌉ RGBA8 targets of the ≤ 8 draw buffers."""
        draw_buffers = min(8, int(self.ctx.info.get("GL_MAX_DRAW_BUFFERS", 8)))
        return max(1, draw_buffers // -(-slices // 4))

    def release(self) -> None:
        for program in self._programs.values():
            program.release()
        self._programs.clear()


def set_uniforms(program, **values) -> None:
    """Set uniforms by name, skipping those the GLSL compiler optimised away."""
    for name, value in values.items():
        if name in program:
            program[name].value = value


def grid_groups(size: tuple[int, int]) -> tuple[int, int, int]:
    """Work groups covering a (width, height) grid of receivers."""
    return (-(-size[0] // LOCAL_SIZE), -(-size[1] // LOCAL_SIZE), 1)


def digest(*arrays) -> str:
    """A key for cached GPU state: the SHA-1 of the arrays' bytes (others by their repr)."""
    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes() if isinstance(a, np.ndarray) else repr(a).encode())
    return h.hexdigest()
