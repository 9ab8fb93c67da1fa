"""Which topics a recorder or player takes: names or glob patterns, minus excludes."""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field


@dataclass
class TopicFilter:
    """Topics matching any `include` (all when empty) and no `exclude`.

    Patterns are shell globs (``/colour/*``); a name without wildcards matches exactly.
    Results are cached per topic, so the recorder pays one dict lookup per message.
    """

    include: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    _cache: dict[str, bool] = field(default_factory=dict, repr=False)

    @classmethod
    def parse(cls, include: str | list[str] = "", exclude: str | list[str] = "") -> TopicFilter:
        """From lists or comma-separated strings (launch parameters)."""

        def split(value):
            items = value.split(",") if isinstance(value, str) else value
            return tuple(i.strip() for i in items if i.strip())

        return cls(split(include), split(exclude))

    def __call__(self, topic: str) -> bool:
        hit = self._cache.get(topic)
        if hit is None:
            hit = (not self.include or any(fnmatch.fnmatchcase(topic, p) for p in self.include)) and not any(
                fnmatch.fnmatchcase(topic, p) for p in self.exclude
            )
            self._cache[topic] = hit
        return hit

    def describe(self) -> str:
        text = ", ".join(self.include) if self.include else "all topics"
        return text + (f" except {', '.join(self.exclude)}" if self.exclude else "")
