"""Running one node as a process: arguments, logging, the hub, signals, spin, exit status."""

from __future__ import annotations

import argparse
import gc
import importlib
import logging
import signal
import sys
from typing import Any

import zmq

from liquidlab.nodes import NODES

from . import hubspawn
from .errors import GraphConfigError, GraphError, ParamError
from .hublink import CLOSE_LINGER_MS
from .memory import keep_freed_memory
from .node import Node
from .params import parse_assignments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `liquidlab run KIND`, which `python -m liquidlab.nodes.KIND` takes too."""
    parser.add_argument("--name", help="instance name (default: the kind)")
    parser.add_argument("--param", "-p", action="append", default=[], metavar="KEY=VALUE", help="set a parameter")
    parser.add_argument("--remap", "-r", action="append", default=[], metavar="FROM:=TO", help="rename a topic")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")


def main(kind: str, argv: list[str]) -> int:
    """`python -m liquidlab.nodes.KIND [options]`: the node `kind` as `liquidlab run KIND` runs it."""
    parser = argparse.ArgumentParser(prog=f"liquidlab run {kind}")
    add_arguments(parser)
    return run_args(kind, parser.parse_args(argv))


def run_args(kind: str, args: argparse.Namespace) -> int:
    """Run the node `kind` with the options of `add_arguments`; 2 for a bad kind, parameter or remap."""
    try:
        params = parse_assignments(args.name or kind, args.param)
        remap = dict(_remap(r) for r in args.remap)
        cls = node_class(kind)
    except (ParamError, GraphConfigError, KeyError, ValueError) as exc:
        print(f"liquidlab run: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return 2
    return run_node(cls, args.name, params, remap, args.duration)


def _remap(text: str) -> tuple[str, str]:
    source, sep, target = text.partition(":=")
    if not sep or not source or not target:
        raise ValueError(f"--remap {text!r}: expected FROM:=TO")
    return source, target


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
    keep_freed_memory()  # before the model's arrays are made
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
    zmq.Context.instance().destroy(linger=CLOSE_LINGER_MS)
