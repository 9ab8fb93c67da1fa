"""What the render node publishes (DESIGN.md 2.3 and 5)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from .base import Float, Int, Message, NonNegative, Vec3, register


@register
@dataclass(kw_only=True)
class View(Message):
    """The camera: eye, target and up (world, m), vertical field of view, viewport size in pixels."""

    TYPE = "View"
    eye: Vec3
    target: Vec3
    up: Vec3
    fov_deg: Annotated[float, Float(lo=1.0, hi=179.0)]
    width: Annotated[int, Int(lo=1)]
    height: Annotated[int, Int(lo=1)]


@register
@dataclass(kw_only=True)
class Pointer(Message):
    """The window's pointer: position (pixels from top-left), button bits, wheel steps, keys held."""

    TYPE = "Pointer"
    x: float
    y: float
    buttons: Annotated[int, Int(lo=0)] = 0
    wheel: float = 0.0
    keys: list[str] = field(default_factory=list)


@register
@dataclass(kw_only=True)
class RenderStats(Message):
    """Frame rate and frame-time percentiles over the last window."""

    TYPE = "RenderStats"
    fps: NonNegative
    frame_ms_p50: NonNegative
    frame_ms_p99: NonNegative
    frames: Annotated[int, Int(lo=0)] = 0


@register
@dataclass(kw_only=True)
class RenderFrame(Message):
    """One finished frame (header stamp: when it finished) and the simulation tick it shows."""

    TYPE = "RenderFrame"
    frame: Annotated[int, Int(lo=0)]
    containers_tick: Annotated[int, Int(lo=0)] = 0
