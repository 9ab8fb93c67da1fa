"""The runtime's errors. Each carries a message that names the bad thing and says why."""

from __future__ import annotations


class GraphError(RuntimeError):
    """The graph cannot be reached or set up (bad name, runtime directory, hub)."""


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
