"""Input: the held container's pose and raw tracker samples."""

from __future__ import annotations

from typing import Annotated, Literal

from .base import Count, Message, Meta, Quat, Vec3, register


@register
class Pose(Message, kw_only=True):
    """Where a held container is: its frame origin (m, world) and orientation [w, x, y, z]."""

    TYPE = "Pose"
    target: str
    position: Vec3
    orientation: Quat


@register
class TrackerSample(Message, kw_only=True):
    """One ISOTRAK II record: position (cm, device frame), Euler angles (deg), button, status."""

    TYPE = "TrackerSample"
    station: Annotated[int, Meta(ge=1)]
    position_cm: Vec3
    euler_deg: Vec3
    button: Count = 0
    status: Literal["ok", "stale", "resyncing", "disconnected", "baud-mismatch"] = "ok"
