"""The shared fixtures: nothing a test starts may outlive pytest, even a pytest killed from outside,
nor leave files in the runtime folder.

A CI timeout kills pytest with SIGTERM or SIGKILL, so no teardown runs; a node left running
(and the hub it auto-started) once skewed benchmarks for 90 minutes. Here a child pytest starts
a talker through the ``procs`` fixture and is killed; its processes must end on their own.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from functools import partial
from pathlib import Path

import pytest

from liquidlab.nodes.runtime import graph as g
from liquidlab.nodes.runtime.hub import HUB_EXPIRY_S
from liquidlab.nodes.runtime.hubspawn import IDLE_EXIT_S

# The child's test: the project's fixtures, loaded from their file (the child collects only
# tmp_path), a talker that auto-starts a hub, then a block until the child is killed.
CHILD_TEST = """
import importlib.util, json, os, time

spec = importlib.util.spec_from_file_location("liquidlab_shared_fixtures", {conftest!r})
shared = importlib.util.module_from_spec(spec)
spec.loader.exec_module(shared)
graph, procs = shared.graph, shared.procs


def test_talk_and_block(procs):
    talker = procs.node("talker")
    with open({report!r} + ".part", "w") as f:
        json.dump({{"graph": procs.graph, "talker": talker.pid}}, f)
    os.replace({report!r} + ".part", {report!r})
    time.sleep(600)
"""


def in_graph(pid: int, graph_name: str) -> bool:
    """Whether `pid` is alive (not a zombie) and runs in the graph (a reused pid does not)."""
    proc = Path(f"/proc/{pid}")
    try:
        environ = (proc / "environ").read_bytes().split(b"\0")
        state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z" and f"LIQUIDLAB_GRAPH={graph_name}".encode() in environ


def gone(pid: int, graph_name: str) -> bool:
    """For `wait`: named, so that a timeout says what was still there."""
    return not in_graph(pid, graph_name)


def hub_gone(graph_name: str) -> bool:
    """For `wait`: the graph's lock is free (what `_kill_graph_hub` reads the pid from)."""
    return not g.hub_running(graph_name)


def folder_gone(graph_name: str) -> bool:
    """For `wait`: the graph's runtime folder (lock, sockets, the auto-started hub's log) is gone."""
    return not g.endpoints(graph_name).directory.exists()


def start_child(procs, tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """A child pytest running CHILD_TEST; returns it and the path its report will have."""
    tmp_path.mkdir(exist_ok=True)
    report = tmp_path / "report.json"
    test = tmp_path / "test_child.py"
    test.write_text(CHILD_TEST.format(conftest=str(Path(__file__).with_name("conftest.py")), report=str(report)))
    (tmp_path / "pytest.ini").write_text("[pytest]\n")  # the child's rootdir: not the project's settings
    with (tmp_path / "child.log").open("w") as log:
        child = procs.popen(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test)],
            cwd=tmp_path,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    return child, report


@pytest.mark.timeout(90)
def test_a_killed_pytest_leaves_no_node_and_no_hub(procs, wait, tmp_path):
    """Two child pytests at once (the hub's idle wait is most of the time), one killed with
    SIGKILL and one with SIGTERM."""
    children = {sig: start_child(procs, tmp_path / sig.name) for sig in (signal.SIGKILL, signal.SIGTERM)}
    started = {}
    for sig, (child, report) in children.items():
        wait(lambda child=child, report=report: report.exists() or child.poll() is not None, 60)
        assert report.exists(), (report.parent / "child.log").read_text()
        started[sig] = json.loads(report.read_text())
        procs.extra_graphs.append(started[sig]["graph"])  # if the hub outlives the test, teardown kills it
    try:
        for sig, (child, _) in children.items():
            wait(partial(g.hub_running, started[sig]["graph"]), 10)
            child.send_signal(sig)
        for sig, (child, _) in children.items():
            child.wait(5)
            wait(partial(gone, started[sig]["talker"], started[sig]["graph"]), 5)
        # the auto-started hub ends by itself once its last node is gone (it said bye, or expired)
        for sig in children:
            wait(partial(hub_gone, started[sig]["graph"]), IDLE_EXIT_S + HUB_EXPIRY_S + 5)
            # and it leaves nothing: its log said only that it served and exited
            wait(partial(folder_gone, started[sig]["graph"]), 5)
    finally:
        for run in started.values():
            if in_graph(run["talker"], run["graph"]):  # it outlived the child: not the test too
                os.kill(run["talker"], signal.SIGKILL)
