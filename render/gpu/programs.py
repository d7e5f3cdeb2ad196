"""Load GLSL programs from ``render/gpu/shaders/*.glsl``.

One program per file, its stages split by ``#if defined VERTEX_SHADER`` / ``FRAGMENT_SHADER`` /
``COMPUTE_SHADER`` (the moderngl-window convention); defines are prepended after ``#version``.
"""
from __future__ import annotations

from pathlib import Path

import moderngl

SHADER_DIR = Path(__file__).with_name("shaders")
GLSL_VERSION = "#version 430 core"


def _source(name: str, stage: str, defines: dict | None) -> str:
    body = (SHADER_DIR / name).read_text()
    lines = [GLSL_VERSION, f"#define {stage}"]
    for key, value in (defines or {}).items():
        lines.append(f"#define {key} {value}")
    return "\n".join(lines) + "\n#line 1\n" + body


def load_program(ctx: moderngl.Context, name: str, defines: dict | None = None) -> moderngl.Program:
    """A vertex + fragment program from one file."""
    return ctx.program(
        vertex_shader=_source(name, "VERTEX_SHADER", defines),
        fragment_shader=_source(name, "FRAGMENT_SHADER", defines),
    )


def load_compute(ctx: moderngl.Context, name: str, defines: dict | None = None) -> moderngl.ComputeShader:
    """A compute program from one file."""
    return ctx.compute_shader(_source(name, "COMPUTE_SHADER", defines))
