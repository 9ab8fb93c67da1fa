"""What the verbs share: a hidden CLI node, argparse types, JSON output and field paths."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np

from liquidlab.nodes.runtime.node import Node


class CliNode(Node):
    """The hidden node a verb uses to subscribe or publish (not shown by `node list`)."""

    kind = "cli"
    hidden = True


def cli_node(verb: str) -> CliNode:
    """A hidden node named after the verb; it never starts a hub (a tool only looks)."""
    return CliNode(name=f"_cli_{verb}_{os.getpid()}", auto_hub=False)


def wait_for_hub(node: Node, timeout_s: float = 2.0) -> bool:
    """Spin until the hub has answered one heartbeat (so subscriptions are registered)."""
    end = time.monotonic() + timeout_s
    while not node.hub_connected and time.monotonic() < end:
        node.spin_once(0.05)
    return node.hub_connected


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not > 0")
    return value


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not >= 1")
    return value


def to_json(value: Any) -> str:
    return json.dumps(value, default=_default, separators=(", ", ": "))


def _default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")


def select_field(value: Any, path: str | None) -> Any:
    """`a.b.0.c` into plain nested dicts/lists; KeyError naming the missing part."""
    if not path:
        return value
    for part in path.split("."):
        if isinstance(value, list) and part.lstrip("-").isdigit():
            value = value[int(part)]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            raise KeyError(f"no field {part!r} in {path!r}")
    return value


def out(text: str) -> None:
    print(text, flush=True)


def err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
