"""The `colour` node: diffuses colour on the simulation's ticks and publishes it.

A thin wrapper: `stepper.ColourStepper` steps the colour model on each `/liquid/containers`
(applying that tick's `/liquid/inflow`), `scenes.SceneChoice` decides which `/scene` to use
(a stray one is refused and kept aside). This node subscribes, counts and logs what they
refuse, and publishes at most `heavy_hz` surface and side images, with a keep-alive (in
lockstep: what changed on every tick, then its answer).
"""

from __future__ import annotations

import time

import msgspec

from liquidlab.messages import ChemSummary, ColourSummary, ContainerChemistry, topics
from liquidlab.nodes.chem.contents import Contents
from liquidlab.nodes.colour.model import ColourModel
from liquidlab.nodes.colour.scenes import SceneChoice
from liquidlab.nodes.colour.stepper import ColourStepper
from liquidlab.nodes.runtime.lockstep import Follower
from liquidlab.nodes.runtime.node import Node
from liquidlab.nodes.runtime.params import Param
from liquidlab.nodes.runtime.snapshot import Keeper, digest
from liquidlab.nodes.runtime.ticks import TickTimes
from liquidlab.nodes.runtime.transport import Subscription
from liquidlab.nodes.world.scene import scene_from_message, scene_to_dict

KEEPALIVE_S = 1.0  # an unchanged colour field is re-sent this often (late subscribers)


class ColourNode(Node):
    kind = "colour"
    parameters = (
        Param("method", str, "auto", "surface diffusion method (auto, ftcs, lod, seed)"),
        Param("side_method", str, "auto", "side buffer diffusion method (auto, dct, ftcs, seed_side)"),
        Param("heavy_hz", float, 60.0, "most surface and side colour messages per second", minimum=0.1, dynamic=True),
        Param(
            "lockstep",
            bool,
            False,
            "step on every container state, publish what changed at once and answer on /clock/done (runtime.lockstep)",
        ),
    )

    def __init__(self, **kw):
        super().__init__(**kw)
        self.model: ColourModel | None = None
        self.stepper: ColourStepper | None = None  # the model's, None before the first scene
        self.scenes = SceneChoice()
        self.keeper = Keeper(self, self._capture)
        self._saved_tick: int | None = None
        self.substeps = 0  # diffusion substeps, over every scene
        self._next_heavy = self._next_keepalive = 0.0
        self._changed = True
        self.ticks = TickTimes()
        self.summary_pub = self.publisher(topics.SUMMARY)
        self.chem_pub = self.publisher(topics.CHEM_SUMMARY)
        self.surface_pubs, self.side_pubs, self.volume_pubs = {}, {}, {}  # container name -> its publisher
        self.subscribe(topics.SCENE, self.on_scene)
        self.inflow_sub: Subscription | None = None  # from the first scene on (see _resume)
        # latest: if this node falls behind it steps once over the ticks it missed (stable for
        # any D'), applying their inflow, instead of queueing states it cannot catch up with;
        # in lockstep every tick is stepped, as in every run
        self.follower = Follower(self) if self.params.lockstep else None
        self.subscribe(topics.CONTAINERS, self.on_containers, policy="all" if self.params.lockstep else "latest")
        self.subscribe(topics.VIEW, self.on_view)

    def on_scene(self, msg) -> None:
        """Use a valid /scene as `SceneChoice.offer` decides; count and log why one is not."""
        try:
            spec = scene_from_message(msg.to_plain())
            use = self.scenes.offer(spec)
        except ValueError as exc:  # invalid, or SceneRefused
            self.count("rejected_scenes", str(exc))
            return
        if use:
            self.use_scene(spec)

    def use_scene(self, spec) -> None:
        """Make ``spec`` (a SceneSpec) the colour model's scene, from its initial colours."""
        first = self.model is None
        self.model = ColourModel(spec, method=self.params.method, side_method=self.params.side_method)
        self.stepper = ColourStepper(self.model, Contents(spec) if spec.solutions else None)
        if first:
            self._resume(spec)
        self.scenes.use(spec, time.monotonic())
        self.surface_pubs = {c.name: self.publisher(topics.SURFACE.of(c.name)) for c in spec.containers}
        self.side_pubs = {
            c.name: self.publisher(topics.SIDE.of(c.name))
            for c in spec.containers
            if c.transparent and spec.colour.sides == "dcs"
        }
        self.volume_pubs = {
            c.name: self.publisher(topics.VOLUME.of(c.name))
            for c in spec.containers
            if c.transparent and spec.colour.sides == "volume"
        }

    def _resume(self, spec) -> None:
        """Subscribe to the inflow once the scene is known, from the snapshot's sequence numbers
        when respawned: the hub's history of it (over its own channel) may come after newer
        events, and only a subscription that knows which it already holds takes them then."""
        self.inflow_sub = self.subscribe(topics.INFLOW, self.on_inflow)
        if (found := self.keeper.restore(digest(scene_to_dict(spec)))) is not None:
            # respawned: the pigment fields as they were, and which inflow they already hold
            self.model, self.stepper, self.inflow_sub.last_seq = found[0]
            self._saved_tick = found[1]

    def _capture(self):
        """The model, its stepper and the inflow applied, when it has stepped since the last snapshot."""
        if self.stepper is None or self.stepper.tick is None or self.stepper.tick == self._saved_tick:
            return None
        self._saved_tick = self.stepper.tick
        assert self.inflow_sub is not None  # with the first scene, before any tick
        return (self.model, self.stepper, dict(self.inflow_sub.last_seq)), self.stepper.tick

    def on_inflow(self, msg) -> None:
        """Keep a tick's inflow events for its container states (the hub's history of them
        too: a new node's first state drops those its volumes already hold)."""
        assert self.stepper is not None  # subscribed in use_scene
        self.stepper.add_inflow(msg.tick, msg.events)

    def on_view(self, msg) -> None:
        if self.model is not None:
            self.model.set_view(msg.eye)
            self._changed = True

    def on_containers(self, msg) -> None:
        if self.model is None:
            return
        names = frozenset(c.name for c in msg.containers)
        if (switch := self.scenes.follow(names, time.monotonic())) is not None:
            self.log.warning("%s", switch[1])
            self.use_scene(switch[0])
        if (reason := self.scenes.foreign(names)) is not None:
            self.count("rejected_states", reason)
            return
        with self.ticks.timed():
            self._colour_tick(msg)

    def info(self) -> dict:
        """`node info` adds the colour tick time and the work done (diffusion substeps, side
        buffers, the containers whose side colour waits for someone to draw it)."""
        info = super().info()
        if (ticks := self.ticks.summary()) is not None:
            info["tick_ms"] = ticks
        sides = (
            0
            if self.model is None
            else sum(self.model.fields(c.name)["side"] is not None for c in self.model.scene.containers)
        )
        unseen = [] if self.model is None else sorted(self.model.unseen)
        info["work"] = {"substeps": self.substeps, "side_buffers": sides, "unseen_sides": unseen}
        if self.stepper is not None:  # liquid still lent its container's colour, waiting for its events
            info["owed_ml"] = {name: v * 1e6 for name, v in self.stepper.owed.items() if v > 0}
        return info

    def _colour_tick(self, msg) -> None:
        assert self.stepper is not None  # on_containers waits for a scene
        # Nobody is known not to draw a side before the hub's first answer (a respawned node).
        known, sides = self.link.hub_id is not None, self.side_pubs | self.volume_pubs
        self.stepper.model.unseen = frozenset(name for name, pub in sides.items() if known and not pub.wants())
        try:
            done = self.stepper.step({c.name: c for c in msg.containers}, msg.tick)
        except ValueError as exc:
            self.count("rejected_states", str(exc))
            return
        for reason in done.refused:
            self.count("rejected_inflow", reason)
        for name, volume in done.unexplained.items():
            self.count("unexplained_inflow", f"{name!r} gained {volume:.3g} m^3 before its inflow events")
        self.substeps += done.substeps
        self._changed |= done.changed
        if self.follower is None:
            self._publish(time.monotonic())
        else:
            self._publish_tick(msg.header.stamp)

    def _publish(self, now: float) -> None:
        """Send the summary if anything changed, the heavy images at most `heavy_hz`, and
        both every `KEEPALIVE_S` anyway (``now``: monotonic s)."""
        # Nothing changed (a still field at rest): no new message, but a keep-alive every
        # second for late subscribers. The renderer draws at most 60 fps: no need for every tick.
        if self._changed or now >= self._next_keepalive:
            self.publish_summary()
        if (self._changed and now >= self._next_heavy) or now >= self._next_keepalive:
            self._next_heavy = now + 1.0 / self.params.heavy_hz
            self._next_keepalive = now + KEEPALIVE_S
            self._changed = False
            self.publish_heavy()

    def _publish_tick(self, stamp: int) -> None:
        """Lockstep: what changed at once, and the answer for ``stamp`` (ns) once a renderer
        takes the images (before the first tick its subscription may not have reached us)."""
        if self._changed or stamp == 0:
            self._changed = False
            self.publish_heavy()
        self.publish_summary()
        if all(pub.wants() for pub in self.surface_pubs.values()):
            self.follower.answer(stamp)

    def publish_summary(self) -> None:
        assert self.model is not None and self.stepper is not None and self.stepper.tick is not None  # after a tick
        self.summary_pub.publish(ColourSummary(containers=self.model.summary(), tick=self.stepper.tick))
        if (contents := self.stepper.contents) is not None:  # the pH meter, with the colour summary
            self.chem_pub.publish(chem_summary(contents, self.model, self.stepper.volumes, self.stepper.tick))

    def publish_heavy(self) -> None:
        assert self.model is not None and self.stepper is not None  # after a tick
        for name, pub in self.surface_pubs.items():
            if pub.wants() and (grid := self.model.surface(name)) is not None:
                pub.publish(grid)  # in [0, 1]
        for name, pub in self.side_pubs.items():
            if pub.wants() and (side := self.model.side(name)) is not None:
                pub.publish(side)
        for name, pub in self.volume_pubs.items():  # only for a renderer that asks: megabytes
            if pub.wants() and (volume := self.model.volume(name)) is not None:
                pub.publish(msgspec.structs.replace(volume, tick=self.stepper.tick or 0))


def chem_summary(contents: Contents, model: ColourModel, volumes: dict[str, float], tick: int) -> ChemSummary:
    """`/chem/summary` of ``contents``, the containers holding ``volumes`` (m^3): the pH of
    each as mixed, and its range over the cells of ``model``'s surface grid (the mixed pH
    while none is wet)."""
    containers = []
    for name, volume in volumes.items():
        ph = contents.ph(name, volume)
        low, high = model.ph_range(name) or (ph, ph)
        moles = dict(zip(contents.keys, contents.moles[name].tolist(), strict=True))
        containers.append(ContainerChemistry(name=name, ph=ph, ph_min=low, ph_max=high, volume=volume, moles=moles))
    in_flight = dict(zip(contents.keys, contents.in_flight().tolist(), strict=True))
    return ChemSummary(containers=containers, in_flight=in_flight, tick=tick)
