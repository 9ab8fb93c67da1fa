"""The runtime's errors. Each carries a message that names the bad thing and says why."""

from __future__ import annotations


class GraphError(RuntimeError):
    """The graph cannot be reached or set up (bad name, runtime directory, hub)."""


class GraphConfigError(GraphError):
    """The graph's settings are wrong (its name, $LIQUIDLAB_HUB, $LIQUIDLAB_KEYS, a key file):
    an input error, exit status 2."""


class ParamError(ValueError):
    """A node parameter that is unknown or cannot be converted: names the key and the reason."""

    def __init__(self, node: str, key: str, reason: str):
        super().__init__(f"{node}: parameter {key!r}: {reason}")
        self.node, self.key, self.reason = node, key, reason


class TopicNameError(ValueError):
    """A topic name that does not follow the rules, with a caret under the bad character."""

    def __init__(self, name: str, index: int, reason: str):
        super().__init__(f"bad topic name {reason}:\n  {name}\n  {' ' * index}^")
        self.name = name
