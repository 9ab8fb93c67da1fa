"""Graph-wide messages: the clock and generic commands."""

from __future__ import annotations

from dataclasses import dataclass, field

from .base import Message, Stamp, register


@register
@dataclass(kw_only=True)
class Clock(Message):
    """Simulated time for nodes that follow `/clock` (a recording played with --clock)."""

    TYPE = "Clock"
    stamp: Stamp


@register
@dataclass(kw_only=True)
class ClockDone(Message):
    """A lockstep node's answer to `/clock`: it has done, and published, all its work for
    every tick up to ``stamp`` (ns of simulated time; 0: its outputs before the first tick)."""

    TYPE = "ClockDone"
    node: str
    stamp: Stamp


@register
@dataclass(kw_only=True)
class Command(Message):
    """A command to a node (e.g. `/tracker/zero`, `/play/control`): a verb and plain arguments."""

    TYPE = "Command"
    command: str
    args: dict = field(default_factory=dict)
