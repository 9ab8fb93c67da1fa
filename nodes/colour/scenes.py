"""Which scene the colour node uses, among the `/scene` messages it was sent.

Any node may publish `/scene`. Once the colour node has a scene, a `/scene` that names other
containers does not replace it (a stray scene would make it refuse every container state of
the real one): it is refused with a reason and kept aside, and the colour node switches to it only
when `/liquid/containers` has reported exactly its containers, and not the current scene's, for
`SCENE_SWITCH_S` (the liquid node restarted with another scene). A `/scene` equal to the one in
use (the liquid node latching it again) changes nothing: the colours are kept.

Pure: scenes are `SceneSpec`s, container names plain strings and times monotonic seconds given
by the caller, so a test controls the clock.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from liquidlab.nodes.world.scene import SceneSpec

SCENE_SWITCH_S = 1.0  # s: states of another scene's containers for this long switch to that scene
MAX_SCENES = 8  # scenes kept aside (the latest per set of container names)


class SceneRefused(ValueError):
    """A valid `/scene` not used, since it names other containers than the scene in use."""


class SceneChoice:
    """The scene in use and the scenes kept aside, keyed by their sets of container names."""

    def __init__(self) -> None:
        self.kept: dict[frozenset, SceneSpec] = {}  # container names -> the latest such SceneSpec
        self.spec: SceneSpec | None = None  # the scene in use, None before the first
        self.key: frozenset | None = None  # the container names of the scene in use
        self._matched_at = 0.0  # s: the last states with those names

    def offer(self, spec: SceneSpec) -> bool:
        """Keep ``spec`` aside; whether to use it now: the first scene, or another of the same
        containers. False for the scene in use again; `SceneRefused` for one of other containers."""
        key = names_of(spec)
        self.kept.pop(key, None)
        self.kept[key] = spec
        while len(self.kept) > MAX_SCENES:
            self.kept.pop(next(iter(self.kept)))  # the oldest kept
        if self.spec is not None and spec == self.spec:
            return False
        if self.key is not None and key != self.key:
            raise SceneRefused(
                f"/scene {spec.path!r}: refused: its containers {sorted(key)} are not the "
                f"{sorted(self.key)} of the scene in use; kept aside until "
                f"/liquid/containers reports them for {SCENE_SWITCH_S:g} s"
            )
        return True

    def use(self, spec: SceneSpec, now: float) -> None:
        """Make ``spec`` the scene in use at ``now`` (s), as if its containers were just reported."""
        self.spec, self.key, self._matched_at = spec, names_of(spec), now

    def follow(self, names: frozenset, now: float) -> tuple[SceneSpec, str] | None:
        """Note states of containers ``names`` at ``now`` (s). Returns the kept-aside scene of
        ``names`` and why to switch to it, once they, and not the current scene's, have been
        reported for `SCENE_SWITCH_S`; else None. The caller then `use`s it."""
        if names == self.key:
            self._matched_at = now
        elif names in self.kept and now - self._matched_at >= SCENE_SWITCH_S:
            spec = self.kept[names]
            return spec, (
                f"/liquid/containers has reported {sorted(names)} for {now - self._matched_at:.1f} s: "
                f"switching to the /scene {spec.path!r} that describes them"
            )
        return None

    def foreign(self, names: frozenset) -> str | None:
        """Why states of containers ``names`` cannot be used (some are not in the scene in
        use), or None when they can."""
        assert self.spec is not None and self.key is not None  # asked only once a scene is in use
        extra = names - self.key
        if not extra:
            return None
        return (
            f"/liquid/containers: containers {sorted(extra)} are not in the /scene in use "
            f"({self.spec.path!r}: {sorted(self.key)})"
        )


def names_of(spec: SceneSpec) -> frozenset:
    """The container names of a SceneSpec."""
    return frozenset(c.name for c in spec.containers)
