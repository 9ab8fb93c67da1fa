"""Timers' schedules, a subscription's two ways to its callback, and the receive path's framing
over a real ZeroMQ socket pair."""

from __future__ import annotations

import threading
import time
import types
import uuid

import msgpack
import numpy as np
import pytest
import zmq

from liquidlab.messages import Particles, Pose, codec
from liquidlab.messages.fields import INLINE_BYTES, DecodeError
from liquidlab.nodes.runtime.transport import HEAD_FRAMES, Publisher, Subscription, Timer, recv_ready, send_frames


def ticks(timer: Timer, run_times: list[float]) -> list[float]:
    """The due times a timer gives when its ticks run at `run_times`."""
    out = []
    for now in run_times:
        timer.advance(now)
        out.append(round(timer.due, 9))
    return out


def test_a_late_tick_is_not_repeated_without_catch_up():
    timer = Timer(due=1.0, period=1.0, callback=lambda: None)
    assert ticks(timer, [1.0, 4.5, 4.6]) == [2.0, 4.5, 5.5]  # 4.5: the schedule slips to now


@pytest.mark.parametrize(
    "catch_up, run_times, expected",
    [
        (1, [1.0, 5.5, 5.5, 5.6], [2.0, 4.5, 5.5, 6.5]),  # 3.5 periods late: slips to one behind
        (3, [1.0, 3.5, 3.5, 3.6], [2.0, 3.0, 4.0, 5.0]),  # within three periods: all made up
    ],
)
def test_catch_up_makes_up_late_ticks_up_to_its_bound(catch_up, run_times, expected):
    timer = Timer(due=1.0, period=1.0, callback=lambda: None, catch_up=catch_up)
    assert ticks(timer, run_times) == expected


def test_catch_up_keeps_the_average_rate_through_slow_ticks():
    """A 60 Hz frame timer whose every 10th tick takes 3 periods still ticks 60 times a second."""
    period = 1 / 60
    for catch_up, rate in ((0, (50, 57)), (3, (59.9, 60.1))):  # without: ticks lost
        timer, now, count = Timer(due=period, period=period, callback=lambda: None, catch_up=catch_up), 0.0, 0
        while now < 10.0:
            now = max(now, timer.due)  # the node sleeps until the tick is due
            timer.advance(now)  # as Node._run_timers does, before the callback
            count += 1
            now += (3.0 if count % 10 == 0 else 0.2) * period  # the tick's own work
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
    positions = np.arange(3 * 40_000, dtype=np.float32).reshape(-1, 3)  # over pyzmq's copy threshold
    msg = Particles(positions=positions, colours=np.ones((len(positions), 4), np.float32))
    for seq in (1, 2):
        send_frames(push, codec.encode("/t", msg, "p", seq, 0))  # arrays: numpy buffers, no copy
    for seq in (1, 2):
        frames = recv_ready(pull)
        assert all(isinstance(f, bytes) for f in frames[:HEAD_FRAMES])
        assert all(isinstance(f, zmq.Frame) for f in frames[HEAD_FRAMES:])  # arrays: zero-copy
        envelope, got = codec.decode(frames)
        assert envelope.seq == seq and np.array_equal(got.positions, positions)
    assert recv_ready(pull) is None


def framed_particles() -> Particles:
    """A message whose two arrays are too large for the payload: each has its own frame."""
    rows = INLINE_BYTES // 12 + 1
    return Particles(positions=np.zeros((rows, 3), np.float32), colours=np.ones((rows, 4), np.float32))


def test_recv_ready_after_a_poll_takes_the_message_and_never_blocks_when_the_poll_was_wrong(pair):
    push, pull = pair
    assert recv_ready(pull, polled=True) is None  # nothing there: None, not a blocked node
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
    assert recv_ready(pull, wait=True) is None  # nothing sent: None once RCVTIMEO is up
    assert time.monotonic() - start >= 0.14
    msg = framed_particles()
    pull.setsockopt(zmq.RCVTIMEO, 10_000)
    sender = threading.Timer(0.2, lambda: send_frames(push, codec.encode("/t", msg, "p", 7, 0)))
    sender.start()
    try:
        frames = recv_ready(pull, wait=True)  # blocks until the timer's message comes
    finally:
        sender.join()
    assert codec.decode(frames)[0].seq == 7 and len(frames) == HEAD_FRAMES + 2
    assert all(isinstance(f, bytes) for f in frames[:HEAD_FRAMES])


def _pose_frames(seq: int, x: float = 0.0, version: int = Pose.VERSION, publisher: str = "a:1:x") -> list:
    frames = [
        bytes(memoryview(f))
        for f in codec.encode(
            "/input/pose",
            Pose(target="cup", position=[x, 0, 0], orientation=[1, 0, 0, 0]),
            publisher,
            seq,
            time.time_ns(),
        )
    ]
    if version != Pose.VERSION:
        frames[1] = msgpack.packb(["Pose", version, publisher, seq, 0, 0])
    return frames


def _general_way(sub: Subscription, frames: list) -> None:
    """What Node._route and _deliver do with a message: parse, offer, deliver."""
    try:
        envelope = codec.parse_envelope(frames)
    except DecodeError as exc:
        sub.reject(str(exc))
        return
    sub.offer(envelope, frames)
    sub.deliver()


@pytest.mark.parametrize("msg_type", [Pose, None])  # a typed subscription, and one of a name not in the table
def test_take_counts_and_delivers_as_the_general_way_does(msg_type):
    """Every message through `take` first (the general way when it says no) and through the
    general way alone: the same callbacks, with the same messages, and the same counters."""
    stream = [
        _pose_frames(1, 1.0),  # the first of its type: take does not know it yet
        _pose_frames(2, 2.0),
        _pose_frames(2, 2.0),  # a duplicate
        _pose_frames(5, 5.0),  # seq 3 and 4 never came
        _pose_frames(6, 6.0, publisher="b:2:y"),  # another publisher (a's seq 6 never comes)
        _pose_frames(7, float("nan")),  # refused by both decoders
        _pose_frames(8, 8.0, version=Pose.VERSION + 1),  # newer than this reader
        [b"/input/pose\x00", b"\xc1garbage", b""],  # no envelope
        [b"/input/pose\x00"],  # truncated
        _pose_frames(9, 9.0),  # its callback raises
        _pose_frames(10, 10.0),
    ]
    outcomes, taken = [], []
    for lane in (True, False):
        got = []

        def callback(msg, got=got):
            got.append(msg.position[0])
            if msg.position[0] == 9.0:
                raise RuntimeError("a failing callback")

        sub = Subscription(types.SimpleNamespace(name="probe"), "/input/pose", msg_type, callback, "all")
        for frames in stream:
            took = lane and sub.take(frames)
            taken.append(took)
            if not took:
                _general_way(sub, frames)
        outcomes.append((got, dict(vars(sub.counters), last_reason=None), dict(sub.last_seq)))
    assert outcomes[0] == outcomes[1]
    got, counters, _ = outcomes[0]
    assert got == [1.0, 2.0, 5.0, 6.0, 9.0, 10.0]
    assert counters == {
        "received": 8,
        "delivered": 6,
        "gaps": 3,
        "duplicates": 1,
        "rejected": 4,
        "dropped": 0,
        "callback_errors": 1,
        "last_reason": None,
    }
    # received: each readable envelope not a duplicate, the two refused payloads among them;
    # take had the well-formed ones of a type it had decoded, and nothing else
    assert taken[: len(stream)] == [False, True, True, True, True, False, False, False, False, True, True]


class _Sender:
    """What a Publisher asks of its node: the PUB socket (here a PUSH of a real pair), whether the
    hub is there, and the node's own way to send (Node._send) and latch."""

    def __init__(self, push, ready: bool):
        self.publisher_id, self._pub, self._pub_ready = "probe:1:x", push, ready
        self.sent_by_node, self.latched = 0, []

    def now(self) -> int:
        return 123

    def _send(self, frames: list) -> None:
        self.sent_by_node += 1
        send_frames(self._pub, frames)

    def _latch(self, frames: list) -> None:
        self.latched.append(frames)


@pytest.mark.parametrize("ready", [True, False])
@pytest.mark.parametrize("latched", [False, True])
@pytest.mark.parametrize("rows", [3, INLINE_BYTES // 12 + 1])  # arrays in the payload; in frames of their own
def test_a_publisher_sends_the_frames_the_codec_makes(pair, ready, latched, rows):
    push, pull = pair
    node = _Sender(push, ready)
    pub = Publisher(node, "/t", Particles, latched=latched, heavy=False)
    msgs = [
        Particles(
            positions=np.arange(rows * 3, dtype=np.float32).reshape(rows, 3) + k, colours=np.ones((rows, 4), np.float32)
        )
        for k in range(2)
    ]
    for msg in msgs:
        pub.publish(msg)
    for seq, msg in enumerate(msgs, 1):
        frames = recv_ready(pull, wait=True)
        t_pub = codec.parse_envelope(frames).t_pub
        expected = codec.encode("/t", msg, "probe:1:x", seq, t_pub, codec.FLAG_LATCHED if latched else 0)
        assert [bytes(memoryview(f)) for f in frames] == [bytes(memoryview(f)) for f in expected]
        assert msg.header.seq == seq and msg.header.stamp == 123
    assert pub.count == 2 and pub.bytes == 2 * sum(len(bytes(memoryview(f))) for f in frames)
    # the usual message (no array frames, the hub there, not latched) goes out without Node._send
    assert node.sent_by_node == (0 if ready and not latched and rows == 3 else 2)
    assert len(node.latched) == (2 if latched else 0)
