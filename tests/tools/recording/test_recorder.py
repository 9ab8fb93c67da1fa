"""The recorder on a real graph: every message after the hub started is in the file, SIGKILL loses little."""

from __future__ import annotations

import os
import signal
import time

import pytest

from liquidlab.nodes.runtime import graph as g
from liquidlab.tools.recording import Recording

pytestmark = pytest.mark.timeout(60)


POSE = '{"target": "cup", "position": [0, 0.3, 0], "orientation": [1, 0, 0, 0]}'


def _publish(procs, n: int, rate: float = 200.0):
    """`topic pub` of n poses (it waits for the hub before the first one, unlike a node's first tick)."""
    return procs.start("topic", "pub", "/input/pose", "Pose", POSE, "--times", str(n), "--rate", str(rate))


def _seqs(path, topic="/input/pose"):
    with Recording(path) as rec:
        return rec, [m.envelope.seq for m in rec.messages([topic])]


def test_in_hub_recorder_has_every_message_published_after_the_hub_started(lab, procs, graph, wait, tmp_path):
    out = tmp_path / "all.mcap"
    hub = lab.recording_hub(out)
    wait(lambda: g.hub_running(graph))
    assert _publish(procs, 300).wait(20) == 0
    time.sleep(0.3)
    log = lab.stop(hub)
    rec, seqs = _seqs(out)
    assert not rec.truncated, log
    assert seqs == list(range(1, 301)), log
    assert rec.drops["total"] == 0 and rec.topics["/input/pose"] == "Pose"


def test_recorder_killed_with_sigkill_loses_at_most_the_flush_window(lab, procs, graph, wait, tmp_path):
    procs.start("run", "hub")
    wait(lambda: g.hub_running(graph))
    out = tmp_path / "killed.mcap"
    recorder = lab.verb("record", "-o", str(out), "/input/pose")
    time.sleep(1.0)  # the recorder connects to the capture socket before the talker publishes
    talker = _publish(procs, 2000)
    time.sleep(3.5)
    os.killpg(recorder.pid, signal.SIGKILL)
    killed_at = time.time_ns()
    recorder.wait(5)
    lab.stop(talker)
    rec, seqs = _seqs(out)
    assert rec.truncated and "last complete chunk" in rec.note
    assert seqs == list(range(1, len(seqs) + 1))
    # Everything received up to 0.25 s (the flush period) before the kill is on disk; 0.25 s more
    # for a loaded machine and one of this VM's stalls (~100 ms) just before the kill. A recorder
    # that writes only full chunks or at close would be seconds behind.
    assert killed_at - rec.end_ns < 0.25e9 + 0.25e9, (killed_at - rec.end_ns) / 1e9
