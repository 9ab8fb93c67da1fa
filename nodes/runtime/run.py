"""Running one node as a process: arguments, logging, the hub, signals, spin, exit status."""

from __future__ import annotations

import gc
import importlib
import logging
import signal
import sys
from typing import Any

import zmq

from liquidlab.nodes import NODES

from . import hubspawn
from .errors import GraphError, ParamError
from .node import CLOSE_LINGER_MS, Node


def node_class(kind: str) -> type[Node]:
    """The Node subclass of a kind; KeyError naming the known kinds."""
    if kind not in NODES:
        raise KeyError(f"unknown node {kind!r} (known: hub, {', '.join(sorted(NODES))})")
    module, _, attr = NODES[kind].partition(":")
    return getattr(importlib.import_module(module), attr)


def setup_logging(level: str = "info") -> None:
    logging.basicConfig(
        level=level.upper(),
        stream=sys.stderr,
        force=True,
        format="%(asctime)s.%(msecs)03d %(levelname)s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
    )


def run_node(
    cls: type[Node],
    name: str | None = None,
    params: dict[str, Any] | None = None,
    remap: dict[str, str] | None = None,
    duration_s: float | None = None,
) -> int:
    """Create the node (bad parameters exit 2), make sure the graph has a hub, spin until a signal."""
    setup_logging(str((params or {}).get("log_level", "info")))
    try:
        node = cls(name=name, params=params, remap=remap)
    except (ParamError, GraphError, ValueError) as exc:
        print(f"liquidlab run: {exc}", file=sys.stderr)
        return 2
    try:
        if node.auto_hub:
            hubspawn.ensure_hub(node.graph)
        # Everything made so far (modules, the model, its tables) lives as long as the process:
        # keep it out of the cyclic collector, whose full passes otherwise pause the message loop.
        gc.freeze()
        signal.signal(signal.SIGTERM, lambda *_: node.stop())
        signal.signal(signal.SIGINT, lambda *_: node.stop())
        node.log.info("started in graph %r", node.graph)
        node.spin(duration_s)
        return 0
    finally:
        close_process_node(node)


def close_process_node(node: Node) -> None:
    """Close the node of this process, then the process's ZeroMQ context (release_context)."""
    node.close()
    release_context()


def release_context() -> None:
    """End the process's ZeroMQ context, waiting (at most the sockets' linger) for queued
    messages to leave. pyzmq does not terminate contexts at exit: a process that exited with
    its I/O threads still sending lost what they held, and over tcp with CURVE, busy
    encrypting a burst of 400 KB arrays, it died of SIGSEGV."""
    zmq.Context.instance().destroy(linger=max(CLOSE_LINGER_MS.values()))
