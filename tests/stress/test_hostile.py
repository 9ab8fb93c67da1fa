"""Hostile messages on every topic into a real graph (liquid and colour nodes as processes).

A raw ZeroMQ PUB socket sends, on every topic of ``messages/topics.py`` (and on family members
such as ``/colour/surface/tank``): random bytes, truncated frames, payloads that are not
msgpack, msgpack of the wrong shape, the wrong message type, every field of a valid message
replaced by a wrong type, NaN, infinity, a huge number or a huge array, non-unit quaternions,
unknown targets and valid but extreme poses. Then every node must be alive, still listed and
still publishing; the nodes' rejection counters must have gone up; no callback may have raised
(a message that passed decoding must be refused by the node, not crash its callback); the
ledger must still balance and every published number be finite.
"""

from __future__ import annotations

import json
import time

import msgpack
import numpy as np
import pytest
import zmq

from liquidlab.messages import codec, topics
from liquidlab.messages.base import Message, _specs
from liquidlab.messages.fields import Array
from liquidlab.nodes.runtime import client
from liquidlab.nodes.runtime import graph as g
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(120)

NODES = ("liquid", "colour")
FAMILY = ("tank", "cup", "nosuch")
HUGE = 1e300
HUGE_BYTES = 8 << 20
HUGE_EVENTS = 20_000
TARGETED_ROUNDS = 3
LATEST_REPEAT = 20
LEDGER_TOL = 1e-9


def topic_names() -> list[str]:
    """Every declared topic, families expanded with real and unknown members."""
    return [
        t.name + m if t.name.endswith("/") else t.name
        for t in topics.ALL
        for m in (FAMILY if t.name.endswith("/") else ("",))
    ]


class Hostile:
    """Builds hostile multipart messages for one topic, with increasing sequence numbers."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.seq = 0
        self.publisher = "hostile:0:stress"

    def envelope(self, type_name: str, version: int = 1) -> bytes:
        self.seq += 1
        return msgpack.packb([type_name, version, self.publisher, self.seq, time.time_ns(), 0])

    def frames(self, name: str) -> list[list[bytes]]:
        """Every hostile message for topic ``name``."""
        spec = topics.known(name)
        head = codec.topic_frame(name)
        t = spec.type.TYPE
        out = [
            [head, self.rng.bytes(40), self.rng.bytes(200)],  # random bytes
            [head],  # truncated
            [head, self.envelope(t)],
            [head, b"\xc1\xc1", b"\xc1"],  # not msgpack
            [head, self.envelope(t), b"\xc1\xff\x00"],
            [head, self.envelope(t), msgpack.packb([1, 2, 3])],  # wrong shape
            [head, self.envelope(t), msgpack.packb({"x": 1})],
            [head, self.envelope("Pose" if t != "Pose" else "Clock"), msgpack.packb({})],  # wrong type
            [head, self.envelope("NoSuchType"), msgpack.packb({})],
            [head, self.envelope(t, version=99), msgpack.packb({})],  # future version
            [head, msgpack.packb(["x", "y", 1, 2, 3, 4]), msgpack.packb({})],  # bad envelope
        ]
        if name in (topics.POSE.name, topics.CONTAINERS.name):  # a huge frame
            out.append([head, self.envelope(t), msgpack.packb({}), self.rng.bytes(HUGE_BYTES)])
        return out + [self.encoded(name, payload) for payload in self.mutations(spec.type)]

    def encoded(self, name: str, payload: dict) -> list[bytes]:
        """A message of the payload's ``__type__`` (every array reference points at one buffer)."""
        payload = dict(payload)
        envelope = self.envelope(payload.pop("__type__"))
        return [
            codec.topic_frame(name),
            envelope,
            msgpack.packb(payload, use_bin_type=True),
            np.zeros(12, dtype=np.float32).tobytes(),
        ]

    def mutations(self, cls: type[Message]) -> list[dict]:
        """A valid example of ``cls`` with one field broken at a time (and one huge Inflow)."""
        base = _example(cls)
        if cls.TYPE == "Scene":  # every decodable mutation must still be a bad scene (F5)
            base["world"] = {"rate_hz": -1.0}
        out = []
        for field in base:
            if cls.TYPE == "Scene" and field == "world":
                continue
            for bad in (
                "text",
                None,
                float("nan"),
                float("inf"),
                -HUGE,
                [HUGE] * 3,
                {"__nd__": 0},
                {"__nd__": 0, "dtype": "<f4", "shape": [10**9, 3]},
                [[1, 2], [3]],
            ):
                out.append({**base, field: bad, "__type__": cls.TYPE})
        if cls.TYPE == "Inflow":  # a huge list of events, none of them for a real container
            event = dict(_hostile_inflow()[0], container="nosuch")
            out.append(dict(base, __type__="Inflow", events=[event] * HUGE_EVENTS))
        return out

    def targeted(self, name: str) -> list[list[bytes]]:
        """Well-formed messages with wrong or extreme values, for the topics the nodes read."""
        payloads = {
            "Pose": [{"__type__": "Pose", **fields} for fields in _hostile_poses()],
            "Inflow": [{"__type__": "Inflow", "events": [e], "tick": 0} for e in _hostile_inflow()],
            "ColourSummary": [{"__type__": "ColourSummary", "containers": [e], "tick": 0} for e in _hostile_summary()],
            "Scene": [
                {"__type__": "Scene", "world": {"rate_hz": -1.0}, "colour": {}, "containers": []},
                {"__type__": "Scene", "world": {}, "colour": {"bogus": 1}, "containers": []},
            ],
        }
        header = {"stamp": 0, "seq": 0, "frame": ""}
        spec = topics.known(name)
        repeat = LATEST_REPEAT if spec.policy == "latest" else 1  # the next good message replaces it
        return [self.encoded(name, {**p, "header": header}) for p in payloads.get(spec.type.TYPE, []) * repeat]


def _example(cls: type[Message]) -> dict:
    """A wire payload of ``cls`` built from the field specs' examples (arrays as references)."""
    payload = cls.example()
    for name, spec in _specs(cls).items():
        if isinstance(spec, Array):
            value = spec.example()
            payload[name] = {"__nd__": 0, "dtype": value.dtype.str, "shape": list(value.shape)}
    payload["header"] = {"stamp": 0, "seq": 0, "frame": ""}
    return payload


def _hostile_poses() -> list[dict]:
    unit = [1.0, 0.0, 0.0, 0.0]
    return [
        {"target": "nosuch", "position": [0.0, 0.3, 0.0], "orientation": unit},  # unknown target
        {"target": "tank", "position": [0.0, 0.3, 0.0], "orientation": unit},  # a fixed one
        {"target": "cup", "position": [0.0, 0.3, 0.0], "orientation": [2.0, 0, 0, 0]},  # non-unit
        {"target": "cup", "position": [0.0, 0.3, 0.0], "orientation": [0.0, 0, 0, 0]},
        {"target": "cup", "position": [0.0, 0.3, 0.0], "orientation": [1.0005, 0, 0, 0]},  # nearly unit
        {"target": "cup", "position": [1e6, -1e6, 1e6], "orientation": unit},  # far, valid
        {"target": "cup", "position": [0.05, 0.02, 0.0], "orientation": [0.0, 1.0, 0.0, 0.0]},  # upside down
        {"target": "cup", "position": [0.05, 0.30, 0.0], "orientation": unit},  # back home
    ]


def _hostile_inflow() -> list[dict]:
    event = {
        "container": "tank",
        "position": [0.0, 0.1, 0.0],
        "volume": 1e-7,
        "colour": [1.0, 0, 0, 1],
        "source": "faucet",
    }
    return [
        dict(event, container="nosuch"),
        dict(event, volume=-1.0),
        dict(event, colour=[5.0, -1, 0, 1]),
        dict(event, position=[10.0, 10.0, 10.0]),
        dict(event, source="nonsense", volume=0.0),
        dict(event, volume=1e30),
    ]


def _hostile_summary() -> list[dict]:
    entry = {"name": "cup", "average": [0.5, 0.5, 0.5, 1.0], "weight": 1.0, "pigment": [0.5, 0.5, 0.5, 1.0]}
    return [dict(entry, name="nosuch"), dict(entry, average=[2.0, -1.0, 0.0, 1.0])]


def nodes_by_kind(graph_name: str) -> dict[str, dict]:
    """The registry's entries of this graph, by node kind."""
    return {n["kind"]: n for n in client.query("nodes", graph_name)}


def rejected(entry: dict) -> int:
    """Messages a node refused: at decode (per subscription), as garbage, or by its own checks."""
    return (
        sum(s["rejected"] for s in entry["subscribes"])
        + entry["garbage"]
        + sum(v for k, v in entry["counters"].items() if k.startswith("rejected"))
    )


@pytest.fixture
def lab_graph(procs, graph, wait):
    """The liquid and colour nodes as processes, and a probe node that has heard them both."""
    for kind in NODES:
        procs.start("run", kind)
    got = {"containers": [], "ledger": [], "summary": []}
    probe = Node(name="probe")
    probe.subscribe(topics.CONTAINERS, got["containers"].append, policy="all")
    probe.subscribe(topics.LEDGER, got["ledger"].append, policy="all")
    probe.subscribe(topics.SUMMARY, got["summary"].append, policy="all")

    def heard():
        probe.spin_once(0.05)
        return all(got.values()) and set(NODES) <= set(nodes_by_kind(graph))

    wait(heard, 30)
    yield probe, got
    probe.close()


def test_no_node_dies_of_hostile_messages_on_any_topic(lab_graph, procs, graph):
    probe, got = lab_graph
    before = nodes_by_kind(graph)
    raw = zmq.Context.instance().socket(zmq.PUB)
    raw.connect(g.endpoints(graph).publish)
    hostile, sent = Hostile(np.random.default_rng(8)), 0
    try:
        probe.spin(0.5)  # the raw socket's subscriptions arrive
        for name in topic_names():
            for frames in hostile.frames(name):
                raw.send_multipart(frames)
                sent += 1
                probe.spin_once(0.002)  # `latest` subscribers must see each one
        for _ in range(TARGETED_ROUNDS):  # slowly, past `latest` policies and a full queue
            for name in topic_names():
                for frames in hostile.targeted(name):
                    raw.send_multipart(frames)
                    sent += 1
                    probe.spin_once(0.002)
    finally:
        raw.close(0)
    dead = [p.stdout.read() for p in procs.procs if p.poll() is not None]
    assert not dead, dead
    for key in got:
        got[key].clear()
    probe.spin(1.5)  # heartbeats carry the counters; the nodes go on
    after = nodes_by_kind(graph)
    listed = json.loads(procs.cli("node", "list", "--json").stdout)
    assert set(NODES) <= {n["kind"] for n in listed}
    for kind in NODES:
        assert after[kind]["pid"] == before[kind]["pid"], f"{kind} was restarted"
        assert rejected(after[kind]) > rejected(before[kind]) + 10, (kind, after[kind]["counters"])
        errors = {s["topic"]: s["callback_errors"] for s in after[kind]["subscribes"] if s["callback_errors"]}
        assert not errors, f"{kind}: callbacks raised on messages that passed decoding: {errors}"
    for kind, names in (
        ("liquid", {"rejected_poses", "rejected_colours"}),
        ("colour", {"rejected_inflow", "rejected_scenes"}),
    ):
        assert names <= set(after[kind]["counters"]), (kind, after[kind]["counters"])
    assert len(got["containers"]) > 20 and got["summary"], f"stopped publishing: {after['colour']['counters']}"
    check_published(got)
    assert sent > 500


def check_published(got: dict) -> None:
    """The ledger balances and every published container and colour number is finite."""
    for led in got["ledger"]:
        scale = led.initial + led.poured
        assert abs(led.imbalance) <= LEDGER_TOL * scale, led
    for msg in got["containers"]:
        for c in msg.containers:
            values = [c.base, c.centre, c.orientation, c.tilt, c.outflow_point, [c.volume, c.level_y]]
            assert all(np.isfinite(np.asarray(v, dtype=float)).all() for v in values), c
    for msg in got["summary"]:
        for c in msg.containers:
            assert np.isfinite([c.weight, *c.average, *c.pigment]).all(), c
            assert c.weight >= 0 and 0 <= min(c.average) and max(c.average) <= 1, c


def test_a_foreign_scene_does_not_stop_the_colour_node(lab_graph):
    """F5 (fixed): a well-formed /scene naming other containers than the liquid's used to
    replace the colour node's model, which then refused every /liquid/containers."""
    from liquidlab.messages import Scene

    probe, got = lab_graph
    probe.publisher(topics.SCENE).publish(Scene(world={}, colour={}, containers=[], path="impostor"))
    probe.spin(1.0)
    got["summary"].clear()
    probe.spin(2.5)  # a still field is re-sent once a second (KEEPALIVE_S)
    assert got["summary"], "the colour node stopped publishing"


def test_the_liquid_node_latches_its_scene_again_over_a_foreign_one(lab_graph, wait):
    """A node that starts after a stray /scene still gets the liquid's (the hub latches the last)."""
    from liquidlab.messages import Scene

    probe, _ = lab_graph
    probe.publisher(topics.SCENE).publish(Scene(world={}, colour={}, containers=[], path="impostor"))
    probe.spin(2.5)  # the liquid node answers within a second
    late, scenes = Node(name="late"), []
    late.subscribe(topics.SCENE, scenes.append)
    try:
        wait(lambda: late.spin_once(0.05) or scenes, 10)
        assert [c["name"] for c in scenes[-1].containers] == ["tank", "cup"], scenes[-1].path
    finally:
        late.close()


def test_the_same_scene_again_does_not_reset_the_colours(lab_graph):
    """A /scene equal to the one in use (the liquid node latching it again) changes nothing:
    the cup, moved under the tap, keeps the tap's red (a reset gives it the scene's pale blue)."""
    from liquidlab.messages import Pose, Scene

    probe, got = lab_graph
    scenes = []
    probe.subscribe(topics.SCENE, scenes.append)
    probe.publisher(topics.POSE).publish(
        Pose(target="cup", position=np.array([0.16, 0.30, 0.0]), orientation=np.array([1.0, 0.0, 0.0, 0.0]))
    )
    probe.spin(2.5)
    assert cup(got["summary"][-1]).weight > 0, "the tap has not poured into the cup"
    fields = ("world", "colour", "containers", "faucets", "path")
    probe.publisher(topics.SCENE).publish(Scene(**{k: getattr(scenes[-1], k) for k in fields}))
    got["summary"].clear()
    probe.spin(1.5)
    reds = [cup(m).average[0] for m in got["summary"]]
    assert reds and min(reds) > 0.85, reds  # the tap's red is 0.9, the cup's own 0.75


def cup(summary):
    return [c for c in summary.containers if c.name == "cup"][0]
