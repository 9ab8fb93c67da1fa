"""The `colour` node: diffuses colour on the simulation's ticks and publishes it.

It steps when a `/liquid/containers` message says the simulation advanced (by its `tick`), not
on its own clock, so it stays in step with the liquid node live and in replays. Inflow events of
a tick arrive before that tick's container states (the liquid node publishes them first) and
are applied once the geometry of the tick is known.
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

VOLUME_EPS = 1e-12  # m^3: volume changes below this are round-off, not outflow
KEEPALIVE_S = 1.0   # an unchanged colour field is re-sent this often (late subscribers)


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
        self.tick_ms: list[float] = []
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
        try:
            spec = scene_from_message(msg.to_plain())
        except ValueError as exc:
            self.count("rejected_scenes", str(exc))
            return
        self.model = ColourModel(spec, method=self.params.method, side_method=self.params.side_method)
        self.geometry = ContainerGeometry(spec)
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
        start = time.perf_counter()
        self._colour_tick(msg)
        self.tick_ms = (self.tick_ms + [1e3 * (time.perf_counter() - start)])[-1000:]

    def info(self) -> dict:
        """`node info` adds the colour tick time and the work done (diffusion substeps, side buffers)."""
        info = super().info()
        if self.tick_ms:
            ms = np.array(self.tick_ms)
            info["tick_ms"] = {"p50": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "n": len(ms)}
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
            plain = event.to_plain()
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
                                          rgba=np.clip(grid["rgba"], 0, 1), mask=grid["mask"]))
        for name, pub in self.side_pubs.items():
            if pub.wants() and (side := self.model.side(name)) is not None:
                pub.publish(SideColour(axis=side["axis"], origin=side["origin"], width=side["width"],
                                       top_y=side["top_y"], spacing=side["spacing"],
                                       rgba=np.clip(side["rgba"], 0, 1), fragments=side["fragments"]))
