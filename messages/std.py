"""Graph-wide messages: the clock and generic commands."""

from __future__ import annotations

import msgspec

from .base import Message, Stamp, register


@register
class Clock(Message, kw_only=True):
    """Simulated time for nodes that follow `/clock` (a recording played with --clock)."""

    TYPE = "Clock"
    stamp: Stamp


@register
class ClockDone(Message, kw_only=True):
    """A lockstep node's answer to `/clock`: it has done, and published, all its work for
    every tick up to ``stamp`` (ns of simulated time; 0: its outputs before the first tick)."""

    TYPE = "ClockDone"
    node: str
    stamp: Stamp


@register
class Command(Message, kw_only=True):
    """A command to a node (e.g. `/tracker/zero`, `/play/control`): a verb and plain arguments."""

    TYPE = "Command"
    command: str
    args: dict = msgspec.field(default_factory=dict)
