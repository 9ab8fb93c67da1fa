"""The graph with real processes and real ZeroMQ sockets: hub, heartbeats, latching, faults."""

from __future__ import annotations

import json
import os
import signal
import time

import msgpack
import numpy as np
import pytest
import zmq

from liquidlab.messages import Pose, Scene, codec, topics
from liquidlab.nodes.runtime import graph as g
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(60)


class Probe(Node):
    """An in-test node: records what it receives."""

    kind = "probe"

    def __init__(self, topic=topics.POSE, policy="all", **kw):
        super().__init__(**kw)
        self.got = []
        self.sub = self.subscribe(topic, self.got.append, policy=policy)


def pose(seq_hint=0.0):
    return Pose(target="cup", position=np.array([seq_hint, 0.0, 0.0]), orientation=np.array([1.0, 0, 0, 0]))


def hub_pid(graph_name):
    return g.hub_pid(graph_name)


def test_a_node_process_starts_a_hub_and_its_messages_arrive(procs, graph, wait):
    procs.start("run", "talker", "--param", "rate=50")
    probe = Probe()
    try:
        assert probe.spin_until(lambda: len(probe.got) >= 5)
        assert g.hub_running(graph)
        assert all(m.target == "cup" for m in probe.got)
        seqs = [m.header.seq for m in probe.got]
        assert seqs == sorted(seqs) and probe.sub.counters.gaps == 0
        listed = procs.cli("node", "list", "--json")
        assert listed.returncode == 0
        assert "talker" in [n["name"] for n in json.loads(listed.stdout)]
    finally:
        probe.close()


def test_policies_latest_queue_and_all(procs, graph):
    procs.start("run", "hub")
    sender = Node(name="sender")
    receivers = {p: Probe(policy=p, name=f"r{i}") for i, p in enumerate(("latest", "queue 5", "all"))}
    try:
        pub = sender.publisher(topics.POSE)
        for r in receivers.values():
            assert r.spin_until(lambda r=r: r.hub_connected)
        sender.spin_once(0.3)
        time.sleep(0.3)  # subscriptions reach the sender's PUB through the hub
        for i in range(50):
            pub.publish(pose(float(i)))
        time.sleep(0.5)  # all 50 are queued in each receiver's socket before it looks
        for r in receivers.values():
            r.spin_once(0.5)
            r.spin_once(0.05)
        latest, queue, every = (receivers[p] for p in ("latest", "queue 5", "all"))
        assert [m.header.seq for m in latest.got] == [50]
        assert [m.header.seq for m in queue.got] == [46, 47, 48, 49, 50]
        assert [m.header.seq for m in every.got] == list(range(1, 51))
        assert latest.sub.counters.dropped == 49 and queue.sub.counters.dropped == 45
        assert all(r.sub.counters.gaps == 0 for r in receivers.values())
    finally:
        sender.close()
        for r in receivers.values():
            r.close()


def test_a_flood_past_the_drain_limit_is_delivered_whole_and_timers_still_run(procs, graph):
    """A round reads at most DRAIN_LIMIT messages: the rest wait for the next round, none is lost
    at the boundary, and a timer due meanwhile runs between rounds."""
    from liquidlab.nodes.runtime.executor import DRAIN_LIMIT

    procs.start("run", "hub")
    sender, receiver = Node(name="sender"), Probe(name="flooded")
    ticks = []
    try:
        pub = sender.publisher(topics.POSE)
        assert receiver.spin_until(lambda: receiver.hub_connected)
        # The flood must find the sender connected (else it waits, the newest few kept) and the
        # hub knowing the receiver (else the hub's XPUB drops it), however long joining takes.
        end = time.monotonic() + 20
        while not (sender.link.pub_ready and pub.has_subscribers()) and time.monotonic() < end:
            sender.spin_once(0.05)
        assert sender.link.pub_ready and pub.has_subscribers()
        time.sleep(0.3)  # the subscription reaches the sender's PUB through the hub
        count = 2 * DRAIN_LIMIT + 7
        for i in range(count):
            pub.publish(pose(float(i)))
        time.sleep(1.0)  # all of them queued in the receiver's socket before it looks
        receiver.timer(1e-4, lambda: ticks.append(len(receiver.got)))
        assert receiver.spin_until(lambda: len(receiver.got) >= count, timeout_s=20)
        assert [m.header.seq for m in receiver.got] == list(range(1, count + 1))
        assert receiver.sub.counters.gaps == 0 and receiver.sub.counters.dropped == 0
        assert any(0 < n < count for n in ticks), ticks[:10]  # a timer ran mid-flood
    finally:
        sender.close()
        receiver.close()


@pytest.mark.parametrize(
    "burst, delivered",
    [
        # topic letters: a and b subscribed with policy 'all', l with 'latest'
        ("a1 l1 b1 l2 a2 b2", "a1 b1 l2 a2 b2"),  # the first, an 'all' message, goes at once
        ("l1 a1 l2 b1", "a1 l2 b1"),  # the first is replaced by a newer one
        ("b1 b2 a1 l1 b3", "b1 b2 a1 l1 b3"),
    ],
)
def test_callbacks_run_in_arrival_order_across_subscriptions(procs, graph, burst, delivered):
    """Messages queued together are delivered in the order they arrived, whatever subscription
    they came on; a 'latest' subscription's older message is dropped, not delivered late."""
    procs.start("run", "hub")
    sender, receiver = Node(name="sender"), Node(name="ordered")
    got = []
    try:
        pubs = {t: sender.publisher(f"/order/{t}", Pose) for t in "abl"}
        for t in "abl":
            receiver.subscribe(
                f"/order/{t}",
                lambda m, t=t: got.append(f"{t}{m.header.seq}"),
                policy="latest" if t == "l" else "all",
                msg_type=Pose,
            )
        assert receiver.spin_until(lambda: receiver.hub_connected)
        # the hub's subscribe-all has reached the sender's PUB: what it publishes goes out at once
        assert sender.spin_until(lambda: sender.link.pub_ready)
        time.sleep(0.3)  # the receiver's subscriptions reach the hub
        for item in burst.split():
            pubs[item[0]].publish(pose())
        time.sleep(1.0)  # all of them queued in the receiver's socket before it looks
        assert receiver.spin_until(lambda: len(got) >= len(delivered.split()), timeout_s=10)
        receiver.spin_once(0.2)
        assert got == delivered.split()
    finally:
        sender.close()
        receiver.close()


def raw_publisher(graph_name):
    sock = zmq.Context.instance().socket(zmq.PUB)
    sock.connect(g.endpoints(graph_name).publish)
    return sock


@pytest.mark.parametrize("paced", [False, True])
def test_garbage_gaps_and_duplicates_are_counted_and_reach_no_callback(procs, graph, paced):
    """Sent in one burst (read in one round) or one at a time (each read in a round of its own),
    the same messages give the same deliveries and the same counts."""
    procs.start("run", "hub")
    probe = Probe()
    raw = raw_publisher(graph)
    try:
        assert probe.spin_until(lambda: probe.hub_connected)
        time.sleep(0.3)
        good = [codec.encode("/input/pose", pose(float(s)), "raw:1:x", s, time.time_ns()) for s in (1, 2, 5)]
        rng = np.random.default_rng(0)
        garbage = [
            [b"/input/pose\x00", rng.bytes(30), rng.bytes(50)],  # random bytes
            [b"/input/pose\x00"],  # truncated
            [b"/input/pose\x00", msgpack.packb(["Pose", 1, "raw:2:y", 1, 0, 0]), msgpack.packb({"target": 1})],
            [
                b"/input/pose\x00",
                msgpack.packb(["Pose", 1, "raw:1:x", 3, 0, 0]),
                msgpack.packb({"target": "cup", "position": [0, 0, float("nan")], "orientation": [1, 0, 0, 0]}),
            ],
        ]
        c = probe.sub.counters

        def read():  # one more for each message read
            return c.received + c.duplicates + probe.garbage

        for frames in (good[0], *garbage[:3], good[1], good[1], garbage[3], good[2]):  # good[1] twice
            before = read()
            raw.send_multipart([bytes(memoryview(f)) for f in frames])
            if paced:  # read in a round of its own, which found nothing pending
                assert probe.spin_until(lambda before=before: read() > before, timeout_s=5)
        probe.spin_until(lambda: len(probe.got) == 3)
        probe.spin_once(0.3)
        assert [m.position[0] for m in probe.got] == [1, 2, 5], c
        assert c.rejected == 4 and c.gaps == 1 and c.duplicates == 1  # seq 3 came (rejected: NaN), seq 4 never did
        probe.spin(0.7)  # one heartbeat carries the counters to the registry
        info = procs.cli("topic", "info", "/input/pose", "-v")
    finally:
        raw.close(0)
    # the node keeps running and `topic info -v` shows the counters
    assert "rejected 4" in info.stdout, info.stdout + info.stderr
    probe.close()


def test_a_failing_timer_is_counted_and_logged_and_the_node_runs_on(procs, graph, caplog):
    procs.start("run", "hub")
    ticks = []
    probe = Node(name="fragile")
    probe.timer(0.02, lambda: 1 / 0)
    probe.timer(0.02, lambda: ticks.append(1))
    try:
        probe.spin(0.5)
        assert probe.counters["timer_errors"] >= 5 and len(ticks) >= 5
        tracebacks = [r for r in caplog.records if r.exc_info]
        assert len(tracebacks) == 1 and "ZeroDivisionError" in caplog.text
    finally:
        probe.close()


def test_a_failing_callback_is_counted_and_the_next_message_still_arrives(procs, graph):
    """The second message's callback raises; the third still arrives."""
    procs.start("run", "hub")
    got = []

    def fragile(msg):
        got.append(msg)
        if len(got) == 2:
            raise RuntimeError("the second callback fails")

    probe = Node(name="fragile")
    sub = probe.subscribe(topics.POSE, fragile, policy="all")
    raw = raw_publisher(graph)
    try:
        assert probe.spin_until(lambda: probe.hub_connected)
        time.sleep(0.3)
        for seq in (1, 2, 3):
            before = sub.counters.received
            raw.send_multipart(
                [
                    bytes(memoryview(f))
                    for f in codec.encode("/input/pose", pose(float(seq)), "raw:1:x", seq, time.time_ns())
                ]
            )
            assert probe.spin_until(lambda before=before: sub.counters.received > before, timeout_s=5)
        assert [m.position[0] for m in got] == [1.0, 2.0, 3.0]
        assert sub.counters.callback_errors == 1 and sub.counters.delivered == 3
    finally:
        raw.close(0)
        probe.close()


def test_latched_value_reaches_late_subscribers_and_survives_a_hub_restart(procs, graph, wait):
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    publisher = Node(name="scene_pub")
    try:
        pub = publisher.publisher(topics.SCENE)
        pub.publish(Scene(world={"rate_hz": 120.0}, colour={}, containers=[]))

        def echo_scene():
            proc = procs.start("topic", "echo", "/scene", "--once", "--json", "--field", "world")
            while proc.poll() is None:
                publisher.spin_once(0.05)
            return proc.stdout.read()

        assert json.loads(echo_scene().splitlines()[0]) == {"rate_hz": 120.0}
        old = hub_pid(graph)
        os.kill(old, signal.SIGKILL)
        # the publishing node notices the hub is gone, starts a new one and re-sends its latched value
        end = time.monotonic() + 15
        while time.monotonic() < end and hub_pid(graph) in (None, old):
            publisher.spin_once(0.05)
        assert hub_pid(graph) not in (None, old)
        end = time.monotonic() + 3
        while time.monotonic() < end:
            publisher.spin_once(0.05)
        assert json.loads(echo_scene().splitlines()[0]) == {"rate_hz": 120.0}
    finally:
        publisher.close()


def test_a_topics_history_reaches_late_subscribers_in_order_and_survives_a_hub_restart(procs, graph, wait):
    """A topic that keeps its last N messages (as /liquid/inflow does for a respawned colour
    node, DESIGN 2.4): a late subscriber gets them, oldest first, and so does one that comes
    after the hub was killed (the publisher hands the new hub its history)."""
    kept = topics.Topic("/test/kept", Pose, policy="all", history=5)
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    publisher = Node(name="kept_pub")

    def late_subscriber_gets() -> list[float]:
        probe = Probe(topic=kept)
        try:
            end = time.monotonic() + 5
            while time.monotonic() < end and len(probe.got) < 5:
                probe.spin_once(0.02)
                publisher.spin_once(0.02)
            probe.spin_once(0.2)
            return [m.position[0] for m in probe.got]
        finally:
            probe.close()

    try:
        pub = publisher.publisher(kept)
        for k in range(8):
            pub.publish(pose(float(k)))
        publisher.spin(0.3)
        assert late_subscriber_gets() == [3.0, 4.0, 5.0, 6.0, 7.0]
        old = hub_pid(graph)
        os.kill(old, signal.SIGKILL)
        end = time.monotonic() + 15
        while time.monotonic() < end and hub_pid(graph) in (None, old):
            publisher.spin_once(0.05)
        publisher.spin(1.5)  # the new hub answers a heartbeat: the history is sent again
        assert late_subscriber_gets() == [3.0, 4.0, 5.0, 6.0, 7.0]
    finally:
        publisher.close()


def test_nodes_reconnect_after_the_hub_is_killed(procs, graph):
    procs.start("run", "talker", "--param", "rate=50")
    probe = Probe()
    try:
        assert probe.spin_until(lambda: len(probe.got) >= 3)
        old = hub_pid(graph)
        os.kill(old, signal.SIGKILL)
        before = len(probe.got)
        assert probe.spin_until(lambda: hub_pid(graph) not in (None, old), timeout_s=15)
        assert probe.spin_until(lambda: len(probe.got) >= before + 5, timeout_s=10)
        assert procs.procs[0].poll() is None  # the talker never stopped
    finally:
        probe.close()


def test_two_graphs_side_by_side_do_not_see_each_other(procs, graph, monkeypatch):
    other = f"{graph}b"
    procs.extra_graphs.append(other)
    procs.start("run", "talker", "--param", "target=mine")
    procs.start("run", "talker", "--param", "target=theirs", env={"LIQUIDLAB_GRAPH": other})
    probe = Probe()
    try:
        assert probe.spin_until(lambda: len(probe.got) >= 10)
        assert {m.target for m in probe.got} == {"mine"}
    finally:
        probe.close()


def test_nothing_listens_on_the_network(procs, graph, wait, listening):
    procs.start("run", "talker")
    procs.start("run", "listener")
    wait(lambda: g.hub_running(graph))
    time.sleep(1.0)
    pids = [p.pid for p in procs.procs] + [hub_pid(graph)]
    assert listening(pids) == set()
    mode = os.stat(g.endpoints(graph).directory.parent).st_mode & 0o777
    assert mode == 0o700


def test_a_latched_value_published_before_the_subscriber_connects_still_arrives(procs, graph, wait):
    """The slow-joiner race: subscriber first, publisher publishing at once on start."""
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    probe = Probe(topic=topics.SCENE)
    try:
        probe.spin_once(0.01)  # its snapshot request reaches the hub before there is anything
        publisher = Node(name="fast_pub")
        publisher.publisher(topics.SCENE).publish(Scene(world={"seed": 3}, colour={}, containers=[]))
        end = time.monotonic() + 5
        while time.monotonic() < end and not probe.got:
            probe.spin_once(0.02)
            publisher.spin_once(0.02)
        assert [m.world for m in probe.got] == [{"seed": 3}]
        publisher.close()
    finally:
        probe.close()


def test_start_order_does_not_matter(procs, graph):
    """A subscriber first (it starts the hub), its publisher later: messages flow."""
    procs.start("run", "listener")
    probe = Probe()
    try:
        probe.spin(1.5)
        assert not probe.got
        procs.start("run", "talker", "--param", "rate=40")
        assert probe.spin_until(lambda: len(probe.got) >= 5)
    finally:
        probe.close()


def test_the_graph_clock_follows_clock_messages_with_use_sim_time(procs, graph, wait):
    from liquidlab.messages import Clock

    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    sim = Probe(name="sim", params={"use_sim_time": True})
    clock = Node(name="clock")
    try:
        assert sim.now() == 0  # no /clock yet
        pub = clock.publisher(topics.CLOCK)
        end = time.monotonic() + 10
        while sim.now() != 5_000_000_000 and time.monotonic() < end:
            pub.publish(Clock(stamp=5_000_000_000))
            clock.spin_once(0.05)
            sim.spin_once(0.05)
        assert sim.now() == 5_000_000_000
        out = sim.publisher(topics.POSE)
        msg = pose()
        out.publish(msg)
        assert msg.header.stamp == 5_000_000_000  # messages are stamped with the graph clock
    finally:
        clock.close()
        sim.close()


def test_remap_renames_a_nodes_topic(procs, graph):
    procs.start("run", "talker", "--param", "rate=40", "--remap", "/input/pose:=/other/pose")
    probe = Probe(topic="/other/pose")
    plain = Probe(name="plain")
    try:
        assert probe.spin_until(lambda: len(probe.got) >= 5)
        plain.spin(0.5)
        assert plain.got == [] and probe.got[0].target == "cup"
    finally:
        probe.close()
        plain.close()


def io_thread_cpu_ticks(pid: int) -> dict[str, int]:
    """CPU time (clock ticks) of each ZeroMQ I/O thread of a process, by thread name."""
    ticks = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        stat = open(f"/proc/{pid}/task/{tid}/stat").read()
        name, rest = stat[stat.index("(") + 1 : stat.rindex(")")], stat[stat.rindex(")") + 2 :].split()
        if name.startswith("ZMQbg/IO"):
            ticks[name] = int(rest[11]) + int(rest[12])  # utime + stime
    return ticks


def test_the_hub_reads_publishers_and_writes_subscribers_on_separate_io_threads(procs, graph, wait):
    from liquidlab.messages import SurfaceColour

    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    sender, probe = Node(name="sender"), Probe(topic="/test/grid")
    try:
        pub = sender.publisher("/test/grid", SurfaceColour)
        assert probe.spin_until(lambda: probe.hub_connected)
        sender.spin_once(0.3)
        time.sleep(0.3)  # the subscription reaches the sender's PUB through the hub
        before = io_thread_cpu_ticks(hub_pid(graph))
        rgba, mask = np.zeros((160, 160, 4), np.float32), np.ones((160, 160), bool)
        for _ in range(500):  # 218 MB: tens of milliseconds of copying on each side
            pub.publish(SurfaceColour(origin=np.zeros(3), spacing=0.003, rgba=rgba, mask=mask))
        assert probe.spin_until(lambda: len(probe.got) == 500, timeout_s=30)
        after = io_thread_cpu_ticks(hub_pid(graph))
    finally:
        sender.close()
        probe.close()
    assert sorted(after) == ["ZMQbg/IO/0", "ZMQbg/IO/1"]
    busy = {name: after[name] - before.get(name, 0) for name in after}
    assert all(ticks > 0 for ticks in busy.values()), busy  # one thread doing both would leave the other at 0


def test_a_hub_that_exits_cleanly_leaves_no_folder_and_a_standby_hub_takes_over(procs, graph, wait):
    first = procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    standby = procs.start("run", "hub")  # finds the lock held: stands by
    time.sleep(0.5)
    assert g.hub_pid(graph) == first.pid
    first.send_signal(signal.SIGINT)
    assert first.wait(10) == 0
    wait(lambda: g.hub_pid(graph) == standby.pid)
    standby.send_signal(signal.SIGINT)
    assert standby.wait(10) == 0
    assert not (g.runtime_root() / graph).exists(), "nothing of the graph is left behind"


def test_a_stop_that_comes_before_the_hub_serves_still_ends_it(graph):
    """SIGINT to a standby hub just as it takes over (lock taken, sockets not yet bound) must
    end it: the stop is kept, not overwritten when serving starts."""
    import threading

    from liquidlab.nodes.runtime.hub import Hub

    hub = Hub(graph)
    hub.stop()  # as the signal handler does, before run() has bound anything
    done = []
    runner = threading.Thread(target=lambda: done.append(hub.run()), daemon=True)
    runner.start()
    runner.join(5.0)
    assert done == [0], "the hub went on serving after its stop"
    assert not g.hub_running(graph)
