"""The hub's capture copy, with real processes and sockets: made only while a recorder is
connected, and switched on and off without losing or repeating a message on the way through."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import zmq

from liquidlab.messages import Pose, codec
from liquidlab.nodes.runtime import client
from liquidlab.nodes.runtime import graph as g

pytestmark = pytest.mark.timeout(90)

TOPIC = "/test/stream"
PERIOD_S = 0.0005
TOGGLES = 8


def capturing(graph_name: str) -> bool:
    return client.query("hub", graph_name)["capturing"]


def socket(kind: int, endpoint: str, **options) -> zmq.Socket:
    sock = zmq.Context.instance().socket(kind)
    sock.setsockopt(zmq.LINGER, 0)
    for name, value in options.items():
        sock.setsockopt(getattr(zmq, name), value)
    g.connect(sock, endpoint)
    return sock


def publish(endpoint: str, sent: list[int], stop: threading.Event) -> None:
    """Numbered Pose messages every PERIOD_S until `stop`; their sequence numbers go to `sent`."""
    pub = socket(zmq.PUB, endpoint, SNDHWM=100_000)
    msg = Pose(target="cup", position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0]))
    try:
        seq = 0
        while not stop.is_set():
            seq += 1
            pub.send_multipart(codec.encode(TOPIC, msg, "stream:1:x", seq, time.time_ns()))
            sent.append(seq)
            time.sleep(PERIOD_S)
    finally:
        pub.close(linger=0)


def receive(sock: zmq.Socket, got: list[int], stop: threading.Event) -> None:
    """Sequence numbers of what `sock` receives, until `stop` and then a quiet 0.5 s."""
    quiet_since = None
    while True:
        if sock.poll(50):
            got.append(codec.parse_envelope(sock.recv_multipart()).seq)
            quiet_since = None
        elif stop.is_set():
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since > 0.5:
                return


def test_the_capture_copy_is_made_only_while_a_recorder_is_connected_and_switching_loses_nothing(procs, graph, wait):
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    endpoints = g.endpoints(graph)
    assert not capturing(graph)  # nobody records: no copy
    assert "capture copy: off (0 connected" in procs.cli("node", "info", "hub").stdout
    subscriber = socket(zmq.SUB, endpoints.subscribe, RCVHWM=100_000, SUBSCRIBE=codec.topic_frame(TOPIC))
    stop, sent, got = threading.Event(), [], []
    receiver = threading.Thread(target=receive, args=(subscriber, got, stop))
    publisher = threading.Thread(target=publish, args=(endpoints.publish, sent, stop))
    receiver.start()
    publisher.start()
    captured: list[list[int]] = []
    try:
        wait(lambda: got)  # the subscription has reached the publisher through the hub
        for _ in range(TOGGLES):  # each connection restarts the proxy twice, the stream flowing
            recorder = socket(zmq.SUB, endpoints.capture, SUBSCRIBE=b"")
            wait(lambda: capturing(graph))
            if not captured:
                assert "capture copy: on (1 connected" in procs.cli("node", "info", "hub").stdout
            taken: list[int] = []
            end = time.monotonic() + 5
            while len(taken) < 20 and time.monotonic() < end:
                if recorder.poll(100):
                    taken.append(codec.parse_envelope(recorder.recv_multipart()).seq)
            captured.append(taken)
            recorder.close(linger=0)
            wait(lambda: not capturing(graph))
    finally:
        stop.set()
        publisher.join(10)
        receiver.join(10)
        subscriber.close(linger=0)
    assert all(len(taken) == 20 for taken in captured), [len(t) for t in captured]
    assert all(taken == list(range(taken[0], taken[0] + 20)) for taken in captured)  # no hole while on
    first = got[0]
    assert got == sent[first - 1 :], "the subscriber missed or repeated a message while the proxy restarted"
    assert first < captured[0][0] and captured[-1][-1] < got[-1]  # every switch fell inside that span


def test_stopping_a_hub_whose_proxy_has_already_ended_does_not_wait(graph):
    """A hub that cannot bind its control socket stops at once, and its proxy thread, woken
    late on a loaded machine, may see the stop first and end; telling it to stop must then not
    block on a control socket with no peer (the hub hung instead of exiting 2)."""
    from liquidlab.nodes.runtime.hub import Hub

    hub = Hub(graph)
    lock = g.take_hub_lock(hub.endpoints)  # as run() does first: it makes the graph's folder
    assert lock is not None
    proxy = threading.Thread(target=hub._proxy, daemon=True)
    proxy.start()
    assert hub._bound.wait(5.0) and hub._proxy_error is None
    hub._control = hub._ctx.socket(zmq.PAIR)
    hub._control.connect(f"inproc://hub-control-{hub.hub_id}")
    hub._stopping = True
    hub._proxy_go.set()
    proxy.join(5.0)
    assert not proxy.is_alive(), "the proxy thread did not end on seeing the stop"
    stopper = threading.Thread(target=hub._stop_proxy, daemon=True)
    stopper.start()
    stopper.join(5.0)
    assert not stopper.is_alive(), "stopping waited for a proxy that had ended"
    hub._control.close(linger=0)
    hub._capture_events.close(linger=0)
    for path in hub.endpoints.socket_files():
        path.unlink(missing_ok=True)
    g.release_hub_lock(hub.endpoints, lock)
    hub._ctx.term()
