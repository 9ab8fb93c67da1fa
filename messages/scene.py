"""The scene as published on the latched `/scene` topic (DESIGN.md 3.1)."""

from __future__ import annotations

from dataclasses import dataclass, field

from .base import Message, register


@register
@dataclass(kw_only=True)
class Scene(Message):
    """The parsed scene: its sections as plain maps, validated again by liquidlab.launch.scene."""

    TYPE = "Scene"
    world: dict
    colour: dict
    containers: list
    faucets: list = field(default_factory=list)
    path: str = ""
