"""The liquid node as a process: rate, latched scene, balanced ledger, bad poses, heavy topics."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from liquidlab.messages import Pose, topics
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(90)


class Probe(Node):
    kind = "probe"

    def __init__(self, **kw):
        super().__init__(**kw)
        self.got: dict[str, list] = {}

    def listen(self, topic, policy="all"):
        self.got[topic.name] = []
        self.subscribe(topic, self.got[topic.name].append, policy=policy)

    def spin_until(self, predicate, timeout=15.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.spin_once(0.05)
            if predicate():
                return True
        return False


def node_info(procs, name):
    return json.loads(procs.cli("node", "info", name, "--json").stdout)


def test_liquid_node_publishes_its_state_and_rejects_bad_poses(procs, graph):
    procs.start("run", "liquid")
    probe = Probe()
    for topic in (topics.SCENE, topics.CONTAINERS, topics.LEDGER):
        probe.listen(topic)
    pose_pub = probe.publisher(topics.POSE)
    try:
        assert probe.spin_until(lambda: len(probe.got["/liquid/containers"]) >= 120)
        scene = probe.got["/scene"][0]
        assert [c["name"] for c in scene.containers] == ["tank", "cup"]
        states = probe.got["/liquid/containers"]
        ticks = [m.tick for m in states]
        assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))  # one message per tick, none lost
        # 120 Hz of wall time, within a loaded machine's jitter: by the median spacing, as a stall
        # of this VM (~100 ms: 12 ticks skipped, not made up) adds one long gap; 60 or 240 Hz fails
        spacing = np.median(np.diff([m.header.stamp for m in states])) / 1e9
        assert 100 < 1 / spacing < 140, spacing
        ledger = probe.got["/liquid/ledger"][-1]
        total = ledger.initial + ledger.poured
        assert abs(ledger.imbalance) <= 1e-9 * total
        tank = [c for c in states[-1].containers if c.name == "tank"][0]
        assert tank.volume == pytest.approx(5e-3, rel=1e-9)
        # a non-unit quaternion never gets past decoding; an unknown target and a fixed one are
        # rejected by the model and counted; the node keeps running
        for target in ("nosuch", "tank"):
            pose_pub.publish(Pose(target=target, position=np.zeros(3), orientation=np.array([1.0, 0, 0, 0])))
        probe.spin(1.0)
        info = node_info(procs, "liquid")
        assert info["counters"]["rejected_poses"] == 2
        # nobody subscribes to particles: the node publishes none
        assert [p["count"] for p in info["publishes"] if p["topic"] == "/liquid/particles"] == [0]
        probe.listen(topics.PARTICLES, policy="latest")
        assert probe.spin_until(lambda: len(probe.got["/liquid/particles"]) >= 3)
        assert probe.got["/liquid/particles"][-1].positions.shape[1] == 3
    finally:
        probe.close()


def test_a_teleported_and_upside_down_cup_keeps_the_ledger(procs, graph):
    procs.start("run", "liquid")
    probe = Probe()
    probe.listen(topics.LEDGER)
    pose_pub = probe.publisher(topics.POSE)
    try:
        assert probe.spin_until(lambda: len(probe.got["/liquid/ledger"]) >= 10)
        upside_down = np.array([0.0, 1.0, 0.0, 0.0])  # 180 degrees about x
        for k in range(60):
            where = np.array([0.16, 0.30, 0.0]) if k % 2 else np.array([-0.5, 1.0, 0.4])
            pose_pub.publish(
                Pose(target="cup", position=where, orientation=upside_down if k % 3 == 0 else np.array([1.0, 0, 0, 0]))
            )
            probe.spin(0.02)
        probe.spin(0.5)
        for ledger in probe.got["/liquid/ledger"]:
            assert abs(ledger.imbalance) <= 1e-9 * (ledger.initial + ledger.poured)
    finally:
        probe.close()
