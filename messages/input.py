"""Input: the held container's pose and raw tracker samples."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from .base import Int, Message, Quat, Str, Vec3, register


@register
@dataclass(kw_only=True)
class Pose(Message):
    """Where a held container is: its frame origin (m, world) and orientation [w, x, y, z]."""

    TYPE = "Pose"
    target: str
    position: Vec3
    orientation: Quat


@register
@dataclass(kw_only=True)
class TrackerSample(Message):
    """One ISOTRAK II record: position (cm, device frame), Euler angles (deg), button, status."""

    TYPE = "TrackerSample"
    station: Annotated[int, Int(lo=1)]
    position_cm: Vec3
    euler_deg: Vec3
    button: Annotated[int, Int(lo=0)] = 0
    status: Annotated[str, Str(("ok", "stale", "resyncing", "disconnected", "baud-mismatch"))] = "ok"
