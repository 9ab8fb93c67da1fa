"""Lockstep: a run in simulated time, paced by its slowest node instead of the wall clock.

Headless output is offline work: the video must show the demo at its real speed however slow
the machine. So the pacer (the headless renderer) owns the graph's time. It publishes `/clock`
once per simulation tick, stamped with that tick's simulated time, and sends the next only
when every follower has answered the last on `/clock/done`. A follower (a node started with
``lockstep=true``: liquid, colour, script) does its work for the tick, publishes what it made,
and then answers. A node's messages keep their order through the hub, so once every answer
is in, everything the followers made for that tick has arrived too, and what each of them
reads for the next tick (a pose, a colour) is the same in every run.

The pacer starts with a `/clock` of stamp 0, the start: each follower publishes its starting
outputs and answers, so the first frame shows them. The pacer sends a tick (the start
included) again while its answers are late (a follower that had not subscribed yet, or was
restarting); a follower publishes its outputs of that tick again and answers, without redoing
the work, so a node downstream that missed them gets what it waits for.

The followers are named by the launcher, which knows which of its nodes run in lockstep
(``LIQUIDLAB_LOCKSTEP_NODES``); without it, a pacer waits for nobody.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from liquidlab.messages import Clock, ClockDone, topics

from .clock import GraphClock

FOLLOWERS_ENV = "LIQUIDLAB_LOCKSTEP_NODES"
RESEND_AFTER_S = 1.0  # a tick whose answers are this late is sent again


def tick_stamp(tick: int, rate_hz: float) -> int:
    """Simulated time (ns) of simulation tick ``tick`` at ``rate_hz`` ticks per second."""
    return round(tick * 1e9 / rate_hz)


def tick_of(stamp: int, rate_hz: float) -> int:
    """The simulation tick whose simulated time is ``stamp`` (ns): the inverse of :func:`tick_stamp`."""
    return round(stamp * rate_hz / 1e9)


def ticks_by_frame(frame: int, rate_hz: float, fps: float) -> int:
    """How many ticks have run when frame ``frame`` (0, 1, ...) is drawn at time frame / fps:
    the frame shows the state of the last tick at or before its time."""
    return int(frame * rate_hz / fps + 1e-9)


def followers_from_env(own_name: str) -> set[str]:
    """The lockstep nodes of this launch, other than ``own_name``."""
    names = os.environ.get(FOLLOWERS_ENV, "")
    return {n for n in names.split(",") if n and n != own_name}


class Follower:
    """A node's side: answer each tick once its work for it is done and published.

    Parameters
    ----------
    node : Node
        The node; its graph clock follows `/clock` from now on.
    on_tick : callable(stamp_ns) or None
        The work for one tick, run once per new `/clock`, then answered. None: the node
        answers by itself (``answer``), from work triggered by other topics.
    republish : callable() or None
        Publishes the node's outputs of the last tick worked again (before the first tick:
        its starting outputs), before it answers the start or a tick sent again.
    """

    def __init__(
        self, node, on_tick: Callable[[int], None] | None = None, republish: Callable[[], None] | None = None
    ) -> None:
        self.node, self.on_tick, self.republish = node, on_tick, republish
        node.clock = GraphClock(sim=True)
        self.worked: int | None = None  # stamp of the last tick worked
        self._answers = node.publisher(topics.CLOCK_DONE)
        if on_tick is not None:
            node.subscribe(topics.CLOCK, self._on_clock, policy="all")

    def answer(self, stamp: int) -> None:
        """Say that everything up to ``stamp`` (ns) is done and published; the node's graph
        clock is there too (a node that answers by itself follows no `/clock`)."""
        self.node.clock.set(int(stamp))
        self._answers.publish(ClockDone(node=self.node.name, stamp=int(stamp)))

    def _on_clock(self, msg) -> None:
        if msg.stamp and (self.worked is None or msg.stamp > self.worked):
            self.node.clock.set(msg.stamp)
            assert self.on_tick is not None  # subscribed to /clock only with an on_tick
            self.on_tick(msg.stamp)
            self.worked = msg.stamp
        elif self.republish is not None:  # the start, or a tick sent again
            self.republish()
        self.answer(msg.stamp)


class Pacer:
    """The pacer's side: one `/clock` per tick, the next only when every follower has answered.

    Parameters
    ----------
    node : Node
    followers : set of str
        The node names whose answers each tick waits for.

    ``rate_hz``, the simulation's ticks per second, is set once the scene is known; no tick is
    sent before.
    """

    def __init__(self, node, followers: set[str]) -> None:
        self.node, self.followers = node, set(followers)
        self.rate_hz: float | None = None
        node.clock = GraphClock(sim=True)
        self.tick = 0  # ticks sent
        self.answered: dict[str, int] = {}  # follower -> newest stamp answered
        self._clock = node.publisher(topics.CLOCK)
        node.subscribe(topics.CLOCK_DONE, self._on_answer, policy="all")
        self.on_answer: Callable[[], None] | None = None  # called after each answer
        self._send()  # the start
        node.timer(RESEND_AFTER_S / 4, self.resend_if_late)

    @property
    def stamp(self) -> int:
        """Simulated time (ns) of the last tick sent (0 before the first)."""
        if not self.tick:
            return 0
        assert self.rate_hz is not None  # no tick is sent before rate_hz is set
        return tick_stamp(self.tick, self.rate_hz)

    def waiting_for(self) -> list[str]:
        """The followers that have not answered the last tick (before the first: the start)."""
        return sorted(f for f in self.followers if self.answered.get(f, -1) < self.stamp)

    def send_tick(self) -> None:
        """Start the next tick."""
        self.tick += 1
        self._send()

    def late_s(self) -> float:
        """How long (s) the answers to the last tick have been awaited; 0 when none are."""
        return time.monotonic() - self._first_sent if self.waiting_for() else 0.0

    def resend_if_late(self) -> bool:
        """Send the last tick again if its answers are RESEND_AFTER_S late; whether it did."""
        if self.waiting_for() and time.monotonic() - self._sent_at > RESEND_AFTER_S:
            self._send(again=True)
            return True
        return False

    def _send(self, again: bool = False) -> None:
        self._sent_at = time.monotonic()
        if not again:
            self._first_sent = self._sent_at
        self.node.clock.set(self.stamp)
        self._clock.publish(Clock(stamp=self.stamp))

    def _on_answer(self, msg) -> None:
        if msg.node in self.followers and msg.stamp > self.answered.get(msg.node, -1):
            self.answered[msg.node] = msg.stamp
        if self.on_answer is not None:
            self.on_answer()
