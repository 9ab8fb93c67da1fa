"""Shader programs loaded by name from `shaders/NAME.glsl` (one file, two stage sections)."""

from __future__ import annotations

import pathlib

import moderngl

SHADER_DIR = pathlib.Path(__file__).with_name("shaders")
GLSL_VERSION = "#version 330 core"


def source(name: str) -> str:
    """The text of shaders/NAME.glsl; ValueError naming the program if there is none."""
    path = SHADER_DIR / f"{name}.glsl"
    if not path.is_file():
        known = sorted(p.stem for p in SHADER_DIR.glob("*.glsl"))
        raise ValueError(f"shader {name!r}: no such program (known: {', '.join(known)})")
    return path.read_text()


def load(ctx: moderngl.Context, name: str) -> moderngl.Program:
    """Compile shaders/NAME.glsl: its `VERTEX_SHADER` and `FRAGMENT_SHADER` sections."""
    text = source(name)

    def stage(define: str) -> str:
        return f"{GLSL_VERSION}\n#define {define}\n#line 1\n{text}"

    return ctx.program(vertex_shader=stage("VERTEX_SHADER"), fragment_shader=stage("FRAGMENT_SHADER"))
