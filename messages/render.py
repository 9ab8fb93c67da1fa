"""What the render node publishes (DESIGN.md 2.3 and 5)."""

from __future__ import annotations

from typing import Annotated

import msgspec

from .base import Count, Message, Meta, NonNegative, Vec3, register


@register
class View(Message, kw_only=True):
    """The camera: eye, target and up (world, m), vertical field of view, viewport size in pixels."""

    TYPE = "View"
    eye: Vec3
    target: Vec3
    up: Vec3
    fov_deg: Annotated[float, Meta(ge=1.0, le=179.0)]
    width: Annotated[int, Meta(ge=1)]
    height: Annotated[int, Meta(ge=1)]


@register
class Pointer(Message, kw_only=True):
    """The window's pointer: position (pixels from top-left), button bits, wheel steps, keys held."""

    TYPE = "Pointer"
    x: float
    y: float
    buttons: Count = 0
    wheel: float = 0.0
    keys: list[str] = msgspec.field(default_factory=list)


@register
class RenderStats(Message, kw_only=True):
    """Frame rate and frame-time percentiles over the last window."""

    TYPE = "RenderStats"
    fps: NonNegative
    frame_ms_p50: NonNegative
    frame_ms_p99: NonNegative
    frames: Count = 0


@register
class RenderFrame(Message, kw_only=True):
    """One finished frame (header stamp: when it finished) and the simulation tick it shows."""

    TYPE = "RenderFrame"
    frame: Count
    containers_tick: Count = 0
