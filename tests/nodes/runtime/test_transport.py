"""Timers' schedules, and the receive path's framing over a real ZeroMQ socket pair."""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np
import pytest
import zmq

from liquidlab.messages import Particles, codec
from liquidlab.messages.fields import INLINE_BYTES
from liquidlab.nodes.runtime.transport import HEAD_FRAMES, Timer, recv_ready, send_frames


def ticks(timer: Timer, run_times: list[float]) -> list[float]:
    """The due times a timer gives when its ticks run at `run_times`."""
    out = []
    for now in run_times:
        timer.advance(now)
        out.append(round(timer.due, 9))
    return out


def test_a_late_tick_is_not_repeated_without_catch_up():
    timer = Timer(due=1.0, period=1.0, callback=lambda: None)
    assert ticks(timer, [1.0, 4.5, 4.6]) == [2.0, 4.5, 5.5]   # 4.5: the schedule slips to now


@pytest.mark.parametrize("catch_up, run_times, expected", [
    (1, [1.0, 5.5, 5.5, 5.6], [2.0, 4.5, 5.5, 6.5]),   # 3.5 periods late: slips to one behind
    (3, [1.0, 3.5, 3.5, 3.6], [2.0, 3.0, 4.0, 5.0]),   # within three periods: all made up
])
def test_catch_up_makes_up_late_ticks_up_to_its_bound(catch_up, run_times, expected):
    timer = Timer(due=1.0, period=1.0, callback=lambda: None, catch_up=catch_up)
    assert ticks(timer, run_times) == expected


def test_catch_up_keeps_the_average_rate_through_slow_ticks():
    """A 60 Hz frame timer whose every 10th tick takes 3 periods still ticks 60 times a second."""
    period = 1 / 60
    for catch_up, rate in ((0, (50, 57)), (3, (59.9, 60.1))):   # without: ticks lost
        timer, now, count = Timer(due=period, period=period, callback=lambda: None, catch_up=catch_up), 0.0, 0
        while now < 10.0:
            now = max(now, timer.due)               # the node sleeps until the tick is due
            timer.advance(now)                      # as Node._run_timers does, before the callback
            count += 1
            now += (3.0 if count % 10 == 0 else 0.2) * period   # the tick's own work
        assert rate[0] <= count / 10.0 <= rate[1], (catch_up, count)


@pytest.fixture
def pair():
    ctx = zmq.Context.instance()
    push, pull = ctx.socket(zmq.PUSH), ctx.socket(zmq.PULL)
    # An address of its own: a closed socket's inproc name is freed later, by ZeroMQ's reaper,
    # and the next test binding the same name could find it still taken.
    address = f"inproc://test-transport-{uuid.uuid4().hex}"
    pull.bind(address)
    push.connect(address)
    yield push, pull
    push.close(0)
    pull.close(0)


def test_messages_sent_as_frames_arrive_whole_then_recv_ready_says_none(pair):
    push, pull = pair
    assert recv_ready(pull) is None
    positions = np.arange(3 * 40_000, dtype=np.float32).reshape(-1, 3)   # over pyzmq's copy threshold
    msg = Particles(positions=positions, colours=np.ones((len(positions), 4), np.float32))
    for seq in (1, 2):
        send_frames(push, codec.encode("/t", msg, "p", seq, 0))   # arrays: numpy buffers, no copy
    for seq in (1, 2):
        frames = recv_ready(pull)
        assert all(isinstance(f, bytes) for f in frames[:HEAD_FRAMES])
        assert all(isinstance(f, zmq.Frame) for f in frames[HEAD_FRAMES:])   # arrays: zero-copy
        envelope, got = codec.decode(frames)
        assert envelope.seq == seq and np.array_equal(got.positions, positions)
    assert recv_ready(pull) is None


def framed_particles() -> Particles:
    """A message whose two arrays are too large for the payload: each has its own frame."""
    rows = INLINE_BYTES // 12 + 1
    return Particles(positions=np.zeros((rows, 3), np.float32), colours=np.ones((rows, 4), np.float32))


def test_recv_ready_after_a_poll_takes_the_message_and_never_blocks_when_the_poll_was_wrong(pair):
    push, pull = pair
    assert recv_ready(pull, polled=True) is None        # nothing there: None, not a blocked node
    msg = framed_particles()
    send_frames(push, codec.encode("/t", msg, "p", 1, 0))
    assert zmq.zmq_poll([(pull, zmq.POLLIN)], 2000)
    frames = recv_ready(pull, polled=True)
    assert codec.decode(frames)[0].seq == 1 and len(frames) == HEAD_FRAMES + 2
    assert recv_ready(pull, polled=True) is None


def test_recv_ready_waiting_takes_a_message_sent_during_the_wait_and_gives_up_after_rcvtimeo(pair):
    push, pull = pair
    pull.setsockopt(zmq.RCVTIMEO, 150)
    start = time.monotonic()
    assert recv_ready(pull, wait=True) is None               # nothing sent: None once RCVTIMEO is up
    assert time.monotonic() - start >= 0.14
    msg = framed_particles()
    pull.setsockopt(zmq.RCVTIMEO, 10_000)
    sender = threading.Timer(0.2, lambda: send_frames(push, codec.encode("/t", msg, "p", 7, 0)))
    sender.start()
    try:
        frames = recv_ready(pull, wait=True)                  # blocks until the timer's message comes
    finally:
        sender.join()
    assert codec.decode(frames)[0].seq == 7 and len(frames) == HEAD_FRAMES + 2
    assert all(isinstance(f, bytes) for f in frames[:HEAD_FRAMES])
