"""Faults under the launcher with real nodes: kill -9 a node or the hub, the graph carries on."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from liquidlab.messages import topics
from liquidlab.nodes.runtime import graph as g
from liquidlab.nodes.runtime.node import Node

pytestmark = pytest.mark.timeout(90)

DESCRIPTION = """
[[node]]
kind = "talker"
params = { rate = 50.0 }
respawn = true
respawn_delay = 0.2

[[node]]
kind = "listener"
"""


def pids_of(kind: str, graph_name: str) -> list[int]:
    """Pids of `liquidlab run KIND` processes of this graph (from /proc)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
            env = open(f"/proc/{pid}/environ", "rb").read().split(b"\0")
        except OSError:
            continue
        if b"run" in cmd and kind.encode() in cmd and f"LIQUIDLAB_GRAPH={graph_name}".encode() in env:
            found.append(int(pid))
    return found


@pytest.fixture
def launched(tmp_path, graph, procs):
    path = tmp_path / "faults.toml"
    path.write_text(DESCRIPTION)
    env = {**os.environ, "LIQUIDLAB_LOG_DIR": str(tmp_path / "logs")}
    proc = procs.popen(
        [sys.executable, "-m", "liquidlab.tools.cli", "launch", str(path)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    yield proc
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)


def gap_after(kill, probe: Node, got: list, timeout: float = 10.0) -> float:
    """Seconds from `kill()` until the probe receives messages again."""
    end = time.monotonic() + 10
    while len(got) < 5 and time.monotonic() < end:
        probe.spin_once(0.05)
    assert len(got) >= 5, "no messages before the fault"
    kill()
    killed = time.monotonic()
    probe.spin_once(0.1)
    before = len(got)
    while time.monotonic() - killed < timeout:
        probe.spin_once(0.02)
        if len(got) > before + 2:
            return time.monotonic() - killed
    pytest.fail("messages never came back")


def test_a_respawned_node_is_heard_again_within_2_s(launched, graph):
    got = []
    probe = Node(name="probe")
    probe.subscribe(topics.POSE, got.append, policy="all")
    try:
        end = time.monotonic() + 10
        while not pids_of("talker", graph) and time.monotonic() < end:
            probe.spin_once(0.1)
        (pid,) = pids_of("talker", graph)
        gap = gap_after(lambda: os.kill(pid, signal.SIGKILL), probe, got)
        assert gap < 2.0
        assert pids_of("talker", graph) and pids_of("talker", graph) != [pid]
        assert len(pids_of("listener", graph)) == 1  # the other node never stopped
    finally:
        probe.close()


def test_a_killed_hub_is_respawned_and_nodes_reconnect(launched, graph):
    got = []
    probe = Node(name="probe", auto_hub=False)  # only the launcher may restart the hub
    probe.subscribe(topics.POSE, got.append, policy="all")
    try:
        end = time.monotonic() + 10
        while len(got) < 5 and time.monotonic() < end:
            probe.spin_once(0.05)
        hub_pid = g.hub_pid(graph)
        talker = pids_of("talker", graph)
        assert hub_pid is not None and len(talker) == 1
        gap_after(lambda: os.kill(hub_pid, signal.SIGKILL), probe, got)
        assert g.hub_pid(graph) not in (None, hub_pid)
        assert pids_of("talker", graph) == talker  # nodes reconnected, nobody restarted
        assert launched.poll() is None
    finally:
        probe.close()
