"""The scene as published on the latched `/scene` topic (DESIGN.md 3.1)."""

from __future__ import annotations

from typing import Annotated

import msgspec

from .base import Message, about, register


@register
class Scene(Message, kw_only=True):
    """The parsed scene: its sections as plain maps, validated again by liquidlab.nodes.world.scene."""

    TYPE = "Scene"
    world: Annotated[dict, about("the [world] table: rate, gravity, floor, particles per mL, seed (DESIGN 3.1)")]
    colour: Annotated[dict, about("the [colour] table: grid spacing, layers, diffusion, sides (DESIGN 3.1)")]
    containers: Annotated[list, about("the [[container]] tables, one per container (DESIGN 3.1)")]
    faucets: Annotated[list, about("the [[faucet]] tables, one per faucet (DESIGN 3.1)")] = msgspec.field(
        default_factory=list
    )
    path: Annotated[str, about("the scene file it was read from; empty: not from a file")] = ""
    chemistry: Annotated[dict, about("the [chemistry] table (DESIGN 9.1)")] = msgspec.field(default_factory=dict)
    solutions: Annotated[list, about("the [[solution]] tables (DESIGN 9.1)")] = msgspec.field(default_factory=list)
    demo: Annotated[str, about("the keyframe script the lab's script input plays, relative to the scene file")] = ""
