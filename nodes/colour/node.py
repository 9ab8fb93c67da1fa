"""The `colour` node: diffuses colour on the simulation's ticks and publishes it.

It steps when a `/liquid/containers` message says the simulation advanced (by its `tick`), not
on its own clock, so it stays in step with the liquid node live and in replays. Inflow events of
a tick arrive before that tick's container states (the liquid node publishes them first) and
are applied once the geometry of the tick is known.

Any node may publish `/scene`. Once the colour node has a scene, a `/scene` that names other
containers does not replace it (F5: a stray scene made it refuse every container state of the
real one): it is refused with the reason logged and kept aside, and the colour node switches to
it only when `/liquid/containers` has reported exactly its containers, and not the current
scene's, for `SCENE_SWITCH_S` (the liquid node restarted with another scene). A `/scene` equal
to the one in use (the liquid node latching it again) changes nothing: the colours are kept.
"""

from __future__ import annotations

import time

import numpy as np

from liquidlab.launch.scene import scene_from_message
from liquidlab.messages import ColourSummary, ContainerColour, SideColour, SurfaceColour, topics
from liquidlab.nodes.colour.placement import ContainerGeometry
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.runtime.ticks import TickTimes

VOLUME_EPS = 1e-12  # m^3: volume changes below this are round-off, not outflow
KEEPALIVE_S = 1.0   # an unchanged colour field is re-sent this often (late subscribers)
SCENE_SWITCH_S = 1.0  # states of another scene's containers for this long switch to that scene
MAX_SCENES = 8      # scenes kept aside (the latest per set of container names)


class ColourNode(Node):
    kind = "colour"
    parameters = (
        Param("method", str, "auto", "surface diffusion method (auto, ftcs, lod, seed)"),
        Param("side_method", str, "auto", "side buffer diffusion method (auto, dct, ftcs, seed_side)"),
        Param("heavy_hz", float, 60.0, "most surface and side colour messages per second", minimum=0.1),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        self.model: ColourModel | None = None
        self.geometry: ContainerGeometry | None = None
        self.tick = None
        self.volumes: dict[str, float] = {}
        self.pending: list = []
        self._next_heavy = 0.0
        self._next_keepalive = 0.0
        self._changed = True
        self.ticks = TickTimes()
        self.scenes: dict[frozenset, object] = {}   # container names -> the latest such SceneSpec
        self.scene_key: frozenset | None = None     # the container names of the model's scene
        self._matched_at = 0.0                      # last /liquid/containers with those names
        self.substeps = 0
        self.summary_pub = self.publisher(topics.SUMMARY)
        self.surface_pubs: dict = {}
        self.side_pubs: dict = {}
        self.subscribe(topics.SCENE, self.on_scene)
        self.subscribe(topics.INFLOW, lambda msg: self.pending.extend((msg.tick, e) for e in msg.events))
        # latest: if this node falls behind it steps once over the ticks it missed (stable for
        # any D'), applying their inflow, instead of queueing states it cannot catch up with
        self.subscribe(topics.CONTAINERS, self.on_containers, policy="latest")
        self.subscribe(topics.VIEW, self.on_view)

    def on_scene(self, msg) -> None:
        """Use a valid /scene if it names the current scene's containers (or is the first);
        refuse, log and keep aside one that names others (see the module docstring)."""
        try:
            spec = scene_from_message(msg.to_plain())
        except ValueError as exc:
            self.count("rejected_scenes", str(exc))
            return
        key = frozenset(c.name for c in spec.containers)
        self.scenes.pop(key, None)
        self.scenes[key] = spec
        while len(self.scenes) > MAX_SCENES:
            self.scenes.pop(next(iter(self.scenes)))
        if self.model is not None and spec == self.model.scene:
            return      # the same scene again (the liquid node latching it anew): keep the colours
        if self.model is not None and key != self.scene_key:
            self.count("rejected_scenes", f"/scene {spec.path!r}: refused: its containers "
                       f"{sorted(key)} are not the {sorted(self.scene_key)} of the scene in use; "
                       f"kept aside until /liquid/containers reports them for {SCENE_SWITCH_S:g} s")
            return
        self.use_scene(spec)

    def use_scene(self, spec) -> None:
        """Make ``spec`` (a SceneSpec) the colour model's scene, from its initial colours."""
        self.model = ColourModel(spec, method=self.params.method, side_method=self.params.side_method)
        self.geometry = ContainerGeometry(spec)
        self.scene_key = frozenset(c.name for c in spec.containers)
        self._matched_at = time.monotonic()
        self.rate_hz = spec.world.rate_hz
        self.tick, self.volumes, self.pending = None, {}, []
        self.surface_pubs = {c.name: self.publisher(topics.SURFACE.of(c.name)) for c in spec.containers}
        self.side_pubs = {c.name: self.publisher(topics.SIDE.of(c.name)) for c in spec.containers
                          if c.transparent and spec.colour.sides}

    def on_view(self, msg) -> None:
        if self.model is not None:
            self.model.set_view(msg.eye)
            self._changed = True

    def on_containers(self, msg) -> None:
        if self.model is None:
            return
        names = frozenset(c.name for c in msg.containers)
        self._follow_scene(names)
        if names - self.scene_key:
            self.count("rejected_states", f"/liquid/containers: containers {sorted(names - self.scene_key)} "
                       f"are not in the /scene in use ({self.model.scene.path!r}: {sorted(self.scene_key)})")
            return
        with self.ticks.timed():
            self._colour_tick(msg)

    def _follow_scene(self, names: frozenset) -> None:
        """Switch to the kept-aside scene of ``names`` once the liquid node has reported
        those containers, and not the current scene's, for ``SCENE_SWITCH_S``."""
        now = time.monotonic()
        if names == self.scene_key:
            self._matched_at = now
        elif names in self.scenes and now - self._matched_at >= SCENE_SWITCH_S:
            spec = self.scenes[names]
            self.log.warning("/liquid/containers has reported %s for %.1f s: switching to the /scene %r "
                             "that describes them", sorted(names), now - self._matched_at, spec.path)
            self.use_scene(spec)

    def info(self) -> dict:
        """`node info` adds the colour tick time and the work done (diffusion substeps, side buffers)."""
        info = super().info()
        if (ticks := self.ticks.summary()) is not None:
            info["tick_ms"] = ticks
        sides = 0 if self.model is None else sum(
            self.model.fields(c.name)["side"] is not None for c in self.model.scene.containers)
        info["work"] = {"substeps": self.substeps, "side_buffers": sides}
        return info

    def _colour_tick(self, msg) -> None:
        states = {c.name: c for c in msg.containers}
        try:
            moved = self.geometry.update(self.model, states)
        except ValueError as exc:
            self.count("rejected_states", str(exc))
            return
        inflow = self.apply_inflow(states, msg.tick)
        poured = self.account_outflow(states, inflow)
        ticks = 1 if self.tick is None else max(0, msg.tick - self.tick)
        self.tick = msg.tick
        substeps = self.model.step(ticks / self.rate_hz) if ticks else 0
        self.substeps += substeps
        self._changed |= bool(moved or inflow or poured or substeps)
        now = time.monotonic()
        # Nothing changed (a still field at rest): no new message, but a keep-alive every
        # second for late subscribers. The renderer draws at most 60 fps: no need for every tick.
        if self._changed or now >= self._next_keepalive:
            self.publish_summary()
        if (self._changed and now >= self._next_heavy) or now >= self._next_keepalive:
            self._next_heavy = now + 1.0 / self.params.heavy_hz
            self._next_keepalive = now + KEEPALIVE_S
            self._changed = False
            self.publish_heavy()

    def apply_inflow(self, states, tick: int) -> dict[str, float]:
        """Deposit the events of ticks up to `tick`; the volume each container gained (or gave).

        Events of later ticks wait: a burst of catch-up ticks delivers several ticks' inflow
        before their container states, and each must be matched with its own tick's volumes.
        """
        moved: dict[str, float] = {}
        due = [e for t, e in self.pending if t <= tick]
        self.pending = [(t, e) for t, e in self.pending if t > tick]
        if self.tick is None:
            return moved  # the first state's volumes already hold what these events brought
        for event in due:
            # The fields as they are, not ``to_plain()``'s deep copy (a dozen calls an event,
            # tens of events a tick): the model only reads them, never writes into them.
            plain = {name: getattr(event, name) for name in event.specs()}
            donor = self.geometry.donor(plain, states) if plain["source"] == "transfer" else None
            if donor:
                plain["from"] = donor
            try:
                self.model.inflow(plain)
            except ValueError as exc:
                self.count("rejected_inflow", str(exc))
                continue
            moved[plain["container"]] = moved.get(plain["container"], 0.0) + plain["volume"]
            if donor:
                moved[donor] = moved.get(donor, 0.0) - plain["volume"]
        return moved

    def account_outflow(self, states, moved: dict[str, float]) -> bool:
        """Liquid that left a container without an event (pouring, spilling) leaves its colour too.

        Returns whether any did."""
        poured = False
        for name, state in states.items():
            before = self.volumes.get(name)
            self.volumes[name] = state.volume
            if before is None:
                continue
            lost = before + moved.get(name, 0.0) - state.volume
            if lost > VOLUME_EPS:
                self.model.outflow(name, lost, position=state.outflow_point)
                poured = True
        return poured

    def publish_summary(self) -> None:
        self.summary_pub.publish(ColourSummary(containers=[
            ContainerColour(name=s["name"], average=np.asarray(s["average"]), weight=s["weight"],
                            pigment=np.asarray(s["pigment"])) for s in self.model.summary()], tick=self.tick))

    def publish_heavy(self) -> None:
        for name, pub in self.surface_pubs.items():
            if pub.wants() and (grid := self.model.surface(name)) is not None:
                pub.publish(SurfaceColour(origin=grid["origin"], spacing=grid["spacing"],
                                          rgba=grid["rgba"], mask=grid["mask"]))   # in [0, 1]
        for name, pub in self.side_pubs.items():
            if pub.wants() and (side := self.model.side(name)) is not None:
                pub.publish(SideColour(axis=side["axis"], origin=side["origin"], width=side["width"],
                                       top_y=side["top_y"], spacing=side["spacing"],
                                       rgba=side["rgba"], fragments=side["fragments"]))
