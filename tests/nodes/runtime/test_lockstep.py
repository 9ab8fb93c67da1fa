"""Lockstep over a real hub: the pacer sends a tick only when every follower has answered the last."""

from __future__ import annotations

import time

import pytest

from liquidlab.messages import topics
from liquidlab.nodes.runtime import lockstep
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(60)


def test_ticks_and_frames():
    assert lockstep.tick_stamp(3, 120.0) == 25_000_000
    assert [lockstep.ticks_by_frame(k, 120.0, 60.0) for k in range(4)] == [0, 2, 4, 6]
    assert [lockstep.ticks_by_frame(k, 120.0, 25.0) for k in range(6)] == [0, 4, 9, 14, 19, 24]
    assert [lockstep.ticks_by_frame(k, 30.0, 60.0) for k in range(5)] == [0, 0, 1, 1, 2]
    assert lockstep.ticks_by_frame(25 * 1000, 120.0, 25.0) == 120 * 1000  # no drift


class Worker(Node):
    """A follower that records the ticks it works and answers them only when ``hold`` is off."""

    kind = "worker"

    def __init__(self, **kw):
        super().__init__(**kw)
        self.worked, self.hold, self.owed, self.republished = [], False, [], 0
        self.follower = lockstep.Follower(self, on_tick=self.work, republish=self.again)
        self.follower.answer = self._answer_later(self.follower.answer)

    def work(self, stamp):
        self.worked.append(stamp)

    def again(self):
        self.republished += 1

    def _answer_later(self, answer):
        def maybe(stamp):
            self.owed.append(stamp)
            while self.owed and not self.hold:
                answer(self.owed.pop(0))

        return maybe


class Pacing(Node):
    kind = "pacing"

    def __init__(self, followers, **kw):
        super().__init__(**kw)
        self.pacer = lockstep.Pacer(self, followers)
        self.pacer.rate_hz = 100.0
        self.heard = []
        self.subscribe(topics.CLOCK_DONE, lambda m: self.heard.append((m.node, m.stamp)), policy="all")


def spin_all(nodes, until, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for n in nodes:
            n.spin_once(0.005)
        if until():
            return True
    return False


def test_the_pacer_waits_for_every_follower_and_a_resent_tick_is_not_worked_twice(procs, graph):
    procs.start("run", "hub")
    fast, slow = Worker(name="fast"), Worker(name="slow")
    pacing = Pacing({"fast", "slow"})
    nodes = (pacing, fast, slow)
    try:
        # the start: each follower publishes its starting outputs and answers stamp 0
        assert spin_all(nodes, lambda: not pacing.pacer.waiting_for())
        assert fast.republished >= 1 and not fast.worked
        for _ in range(3):
            pacing.pacer.send_tick()
            assert spin_all(nodes, lambda: not pacing.pacer.waiting_for())
        assert fast.worked == slow.worked == [10_000_000, 20_000_000, 30_000_000]
        # a follower that holds its answer holds the pacer
        slow.hold = True
        pacing.pacer.send_tick()
        assert spin_all(nodes, lambda: fast.worked[-1] == 40_000_000 and slow.worked[-1] == 40_000_000)
        assert not spin_all(nodes, lambda: not pacing.pacer.waiting_for(), timeout=0.5)
        assert pacing.pacer.waiting_for() == ["slow"]
        # sent again (late answers): published and answered again, not worked again
        republished = fast.republished
        pacing.pacer._sent_at -= lockstep.RESEND_AFTER_S
        assert pacing.pacer.resend_if_late()
        slow.hold = False
        assert spin_all(nodes, lambda: not pacing.pacer.waiting_for())
        assert spin_all(nodes, lambda: pacing.heard.count(("fast", 40_000_000)) == 2)
        assert fast.worked == slow.worked == [10_000_000, 20_000_000, 30_000_000, 40_000_000]
        assert fast.republished == republished + 1
        assert fast.now() == 40_000_000  # a follower's graph clock is simulated time
        colour_like = lockstep.Follower(Node(name="answers-by-itself"))
        try:
            colour_like.answer(20_000_000)  # what it answers for is its time
            assert colour_like.node.now() == 20_000_000
        finally:
            colour_like.node.close()
    finally:
        for n in nodes:
            n.close()
