"""The replay node as a process, on MCAP files written here in the recording format."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from mcap.writer import Writer

from liquidlab.messages import Pointer, Pose, codec, topics
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(60)

T0 = 1_700_000_000_000_000_000  # log times: ns since the epoch
OFFSETS_S = (0.0, 0.2, 0.3, 0.6, 0.9, 1.2)
BAD = 3  # this pose has a NaN: it must never be published


def pose(x: float) -> Pose:
    return Pose(target="cup", position=np.array([x, 0.3, 0.0]), orientation=np.array([1.0, 0.0, 0.0, 0.0]))


def write_recording(path, offsets=OFFSETS_S):
    """Each MCAP message's data is msgpack.packb([frame0, frame1, ...]), the exact wire frames."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema("Pose", "jsonschema", json.dumps(Pose.json_schema()).encode())
        pose_channel = w.register_channel(topics.POSE.name, "msgpack", schema)
        pointer_channel = w.register_channel(topics.POINTER.name, "msgpack", schema)
        for seq, offset in enumerate(offsets, 1):
            msg = pose(float("nan") if seq - 1 == BAD else offset)
            frames = codec.encode(topics.POSE.name, msg, "rec:1", seq, T0)
            w.add_message(pose_channel, T0 + int(offset * 1e9), codec.pack([bytes(fr) for fr in frames]), T0)
            other = codec.encode(topics.POINTER.name, Pointer(x=1.0, y=2.0), "rec:2", seq, T0)
            w.add_message(pointer_channel, T0 + int(offset * 1e9) + 1, codec.pack([bytes(fr) for fr in other]), T0)
        w.finish()


def start_replay(procs, **params):
    """The node in its own process: `liquidlab run replay --param ...`."""
    return procs.node("replay", **params)


def heard(procs, seconds, until=lambda got: False, **params):
    """The poses on /input/pose for `seconds` after the replay starts (or until `until(poses)`);
    our probe subscribes first, as the liquid node would."""
    procs.start("run", "hub")
    probe, got = Node(name="probe"), []
    try:
        probe.subscribe(topics.POSE, got.append, policy="all")
        probe.spin_once(0.2)
        start_replay(procs, **params)
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until(got):
            probe.spin_once(0.002)
    finally:
        probe.close()
    return got


def test_poses_come_at_their_recorded_times_and_the_bad_one_never(procs, graph, tmp_path):
    path = tmp_path / "run.mcap"
    write_recording(path)
    good = [o for i, o in enumerate(OFFSETS_S) if i != BAD]
    got = heard(procs, 15.0, lambda got: len(got) >= len(good), file=str(path))
    xs = [m.position[0] for m in got]
    np.testing.assert_allclose(xs, good)  # in order, each once, without the NaN
    assert all(m.target == "cup" and np.all(np.isfinite(m.position)) for m in got)
    sent = np.array([m.header.stamp for m in got]) - got[0].header.stamp  # when published
    # 0.15 s: this VM stalls a process for up to ~100 ms (the replay keeps its schedule, so a
    # stall makes one pose late, or the first and so the others early); all at once is 1.2 s off
    np.testing.assert_allclose(sent * 1e-9, good, atol=0.15)
    assert {m.header.seq for m in got} == set(range(1, len(good) + 1))  # republished: our numbering
    info = json.loads(procs.cli("node", "info", "replay", "--json").stdout)
    assert info["counters"]["rejected_poses"] == 1
    assert all(p["topic"] != topics.POINTER.name for p in info["publishes"])


def four_passes(got):
    return sum(m.position[0] == 0.0 for m in got) >= 4


def test_rate_and_loop(procs, graph, tmp_path):
    path = tmp_path / "run.mcap"
    write_recording(path)
    got = heard(procs, 15.0, four_passes, file=str(path), rate="4", loop="true")  # 0.3 s per pass
    xs = [m.position[0] for m in got]
    assert xs.count(0.0) >= 4 and xs.count(1.2) >= 3  # several passes, each whole
    first = [i for i, x in enumerate(xs) if x == 0.0][:2]
    one_pass = [m.header.stamp for m in got[first[0] : first[1]]]
    # 0.15 s, as above: one of this VM's stalls (up to ~100 ms) makes a send late; rate 2 instead
    # of 4 would still be 0.3 s off at the last pose
    np.testing.assert_allclose(
        (np.array(one_pass) - one_pass[0]) * 1e-9, [o / 4 for i, o in enumerate(OFFSETS_S) if i != BAD], atol=0.15
    )


@pytest.mark.parametrize(
    "content, reason",
    [
        (None, "No such file or directory"),
        (b"not an mcap file at all", "not an MCAP file"),
        ("pointer-only", "no /input/pose messages (topics: /render/pointer)"),
    ],
)
def test_unusable_files_stop_the_node_naming_the_file(procs, graph, tmp_path, content, reason):
    path = tmp_path / "rec.mcap"
    if content == "pointer-only":
        with open(path, "wb") as f:
            w = Writer(f)
            w.start()
            ch = w.register_channel(topics.POINTER.name, "msgpack", 0)
            frames = codec.encode(topics.POINTER.name, Pointer(x=1.0, y=2.0), "rec:2", 1, T0)
            w.add_message(ch, T0, codec.pack([bytes(fr) for fr in frames]), T0)
            w.finish()
    elif content is not None:
        path.write_bytes(content)
    proc = start_replay(procs, file=str(path))
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert str(path) in out and reason in out
