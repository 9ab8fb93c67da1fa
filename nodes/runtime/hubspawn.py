"""Starting a hub for a graph that has none (what `liquidlab run NODE` does on its own)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from . import graph

#: An auto-started hub exits after this long with no node registered.
IDLE_EXIT_S = 10.0


def spawn_hub(graph_name: str) -> subprocess.Popen:
    """Start `liquidlab run hub` detached (its own session) so it outlives the node that started it."""
    ep = graph.endpoints(graph_name)
    ep.directory.mkdir(mode=0o700, exist_ok=True)
    env = dict(os.environ, LIQUIDLAB_GRAPH=graph_name, PYTHONUNBUFFERED="1")
    with open(ep.directory / graph.AUTO_HUB_LOG, "ab") as log:
        return subprocess.Popen(
            [sys.executable, "-m", "liquidlab.tools.cli", "run", "hub", "--param", f"idle_exit={IDLE_EXIT_S}"],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            env=env,
            start_new_session=True,
        )


def ensure_hub(graph_name: str, timeout_s: float = 5.0) -> bool:
    """Start a hub unless one runs; wait until it holds the lock. Returns whether one was started."""
    if graph.hub_running(graph_name):
        return False
    proc = spawn_hub(graph_name)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if graph.hub_running(graph_name):
            return True
        if proc.poll() is not None and not graph.hub_running(graph_name):
            break
        time.sleep(0.02)
    log = graph.endpoints(graph_name).directory / graph.AUTO_HUB_LOG
    lines = log.read_text(errors="replace").strip().splitlines() if log.exists() else []
    raise graph.GraphError(
        f"could not start a hub for graph {graph_name!r}" + (f": {lines[-1]}" if lines else "") + f" (see {log})"
    )
