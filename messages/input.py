"""Input: the held containers' poses, the one the mouse picked, and raw tracker samples."""

from __future__ import annotations

from typing import Annotated, Literal

from .base import Count, Message, Meta, Quat, Vec3, about, register


@register
class Pose(Message, kw_only=True):
    """Where a held container is: its frame origin (m, world) and orientation [w, x, y, z]."""

    TYPE = "Pose"
    target: Annotated[str, about("the held container it moves (a scene container's name)")]
    position: Annotated[Vec3, about("the container frame's origin (its cavity's bottom centre), world", "m")]
    orientation: Annotated[Quat, about("the container's rotation, body to world, [w, x, y, z]", "1")]


@register
class Picked(Message, kw_only=True):
    """The held container the mouse moves: picked with a click on it in the window."""

    TYPE = "Picked"
    target: Annotated[str, about("the held container's name (a scene container's)")]


@register
class TrackerSample(Message, kw_only=True):
    """One ISOTRAK II record: position (cm, device frame), Euler angles (deg), button, status."""

    TYPE = "TrackerSample"
    station: Annotated[int, Meta(ge=1), about("the tracker station (sensor) number")]
    position_cm: Annotated[Vec3, about("the sensor's position, device frame (+x forward, +y right, +z down)", "cm")]
    euler_deg: Annotated[Vec3, about("the sensor's azimuth, elevation and roll", "degrees")]
    button: Annotated[Count, about("the stylus button: 1 pressed, 0 released (or no stylus)")] = 0
    status: Annotated[
        Literal["ok", "stale", "resyncing", "disconnected", "baud-mismatch"],
        about("the serial link; when not ok, position and angles are the last record's"),
    ] = "ok"
